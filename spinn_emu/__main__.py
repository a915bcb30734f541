from spinn_emu.cli import main

raise SystemExit(main())
