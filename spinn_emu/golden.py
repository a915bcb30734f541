"""``spinn_emu golden-check [DIR...]``: run the golden traces through the chip kernels.

Every ``*.json`` file under each DIR (recursively; default the project's own
copy, ``tests/golden``) is one golden case: IF_curr_exp, IF_cond_exp,
IZK_curr_exp or SpikeSourcePoisson (format: ``tests/golden/README.md``).  Each is
run through the same compiled kernel functions the emulated chip calls
(:mod:`spinn_emu.core.kernels`), and every output word is compared exactly:

* neurons: V / isyn_exc / isyn_inh (and U; for IF_cond_exp also gsyn_exc /
  gsyn_inh) at the recording point of every tick, the spike ticks, the
  chip-side constants, and the series in ``extra`` (the end-of-tick state;
  for IF_cond_exp also the conductance currents i_exc / i_inh);
* Poisson: the counts of every source in every tick, the totals, the first 64
  RNG outputs, the RNG state after init and at the end, and the per-source
  constants.

One line per case (``PASS lif/iofs_1p0 (1000 ticks)`` or ``FAIL ...: first
difference``), then a summary.  Exit status 0 if all pass, 1 if any fails, 2
on a missing directory, a directory with no cases, an unreadable file or
malformed JSON.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

#: The project's golden set: tests/golden beside the package (a source checkout).
DEFAULT_DIR = Path(__file__).resolve().parent.parent / "tests" / "golden"

MODEL_LIF = "IF_curr_exp"
MODEL_LIF_COND = "IF_cond_exp"
MODEL_IZK = "IZK_curr_exp"
MODEL_POISSON = "SpikeSourcePoisson"


class CaseError(Exception):
    """A golden file that cannot be run (missing fields, wrong shapes)."""


class _Diff:
    """Collects the first difference of a case.

    Scalar fields and constants are checked in the order given; among the
    per-tick series the earliest differing tick is reported (ties go to the
    series registered first), so the line names the first tick that is wrong.
    """

    def __init__(self):
        self._scalar: str | None = None
        self._tick: tuple[int, int, str] | None = None
        self._n_series = 0

    @property
    def first(self) -> str | None:
        if self._scalar is not None:
            return self._scalar
        return None if self._tick is None else self._tick[2]

    def field(self, name: str, got, expected) -> None:
        if self._scalar is None and got != expected:
            self._scalar = f"field {name}: got {got!r} expected {expected!r}"

    def missing(self, text: str) -> None:
        if self._scalar is None:
            self._scalar = text

    def series(self, name: str, got, expected) -> None:
        """Per-tick series; a length mismatch counts as a difference at the end."""
        order = self._n_series
        self._n_series += 1
        got = [int(x) for x in got]
        expected = [int(x) for x in expected]
        hit = None
        for t, (g, e) in enumerate(zip(got, expected)):
            if g != e:
                hit = (t, order, f"tick {t} field {name}: got {g} expected {e}")
                break
        if hit is None and len(got) != len(expected):
            t = min(len(got), len(expected))
            hit = (t, order, f"field {name}: got {len(got)} values expected {len(expected)}")
        if hit is not None and (self._tick is None or hit[:2] < self._tick[:2]):
            self._tick = hit

    def spikes(self, name: str, got: list[int], expected: list[int]) -> None:
        """Spike-tick lists: the difference is placed at the first tick that disagrees."""
        order = self._n_series
        self._n_series += 1
        if got == expected:
            return
        k = 0
        while k < len(got) and k < len(expected) and got[k] == expected[k]:
            k += 1
        cands = [x[k] for x in (got, expected) if k < len(x)]
        t = min(cands)
        g = "spike" if t in got else "no spike"
        e = "spike" if t in expected else "no spike"
        hit = (t, order, f"tick {t} field {name}: got {g} expected {e} "
                         f"({len(got)} vs {len(expected)} spikes)")
        if self._tick is None or hit[:2] < self._tick[:2]:
            self._tick = hit

    def constants(self, prefix: str, got: dict, expected: dict) -> None:
        for key, exp in expected.items():
            if key not in got:
                self.missing(f"field {prefix}{key}: not produced by the kernel "
                             f"(expected {exp!r})")
            else:
                self.field(prefix + key, got[key], exp)


def _req(d: dict, *keys):
    for k in keys:
        if not isinstance(d, dict) or k not in d:
            raise CaseError(f"missing field {k!r}")
        d = d[k]
    return d


# ---------------------------------------------------------------------------
# Neuron cases
# ---------------------------------------------------------------------------

def _neuron_inputs(case: dict):
    n_ticks = int(_req(case, "n_ticks"))
    inp = _req(case, "inputs")
    w_exc = [int(x) for x in _req(inp, "w_int_exc")]
    w_inh = [int(x) for x in _req(inp, "w_int_inh")]
    if len(w_exc) < n_ticks or len(w_inh) < n_ticks:
        raise CaseError("inputs shorter than n_ticks")
    shifts = np.array([int(_req(inp, "shift_exc")), int(_req(inp, "shift_inh"))],
                      dtype=np.uint32)
    words = [int(w) for w in _req(case, "host_param_words")]
    return n_ticks, w_exc, w_inh, shifts, words


def _lif_constants(L, core) -> dict:
    """The chip-side constants of a LIF core (IF_curr_exp or IF_cond_exp: ``L`` is
    :mod:`.lif` or :mod:`.lif_cond`, which share these rows)."""
    from .core.kernels.exp_synapse import (
        SYN_DECAY_EXC, SYN_DECAY_INH, SYN_INIT_EXC, SYN_INIT_INH,
    )
    p, st, sy = core.params, core.state, core.syn
    return {
        "exp_tc": int(p[L.P_EXP_TC, 0]), "r_membrane": int(p[L.P_R_MEMBRANE, 0]),
        "t_refract": int(p[L.P_T_REFRACT, 0]), "v_rest": int(p[L.P_V_REST, 0]),
        "v_reset": int(p[L.P_V_RESET, 0]), "i_offset": int(p[L.P_I_OFFSET, 0]),
        "v_init": int(st[L.S_V, 0]), "refract_timer_init": int(st[L.S_REFRACT, 0]),
        "v_thresh": int(p[L.P_V_THRESH, 0]),
        "decay_exc": int(sy[SYN_DECAY_EXC, 0]), "init_exc": int(sy[SYN_INIT_EXC, 0]),
        "decay_inh": int(sy[SYN_DECAY_INH, 0]), "init_inh": int(sy[SYN_INIT_INH, 0]),
        "isyn_exc_init": int(st[L.S_ISYN_EXC, 0]), "isyn_inh_init": int(st[L.S_ISYN_INH, 0]),
    }


def _run_lif_core(case, L, core, rec_series) -> tuple[dict, list[int]]:
    """Drive a one-neuron LIF core through the case's ring-buffer values: the
    ``rec_series`` (name -> record row) at the recording point, the state in ``extra``."""
    n_ticks, w_exc, w_inh, shifts, _ = _neuron_inputs(case)
    st = core.state
    syns = np.zeros(2, dtype=np.uint16)
    rec = core.new_record()
    spiked = core.new_spiked()
    out = {k: [] for k in (*rec_series, "refract_timer", "v_end", "refract_timer_end",
                           "isyn_exc_end", "isyn_inh_end")}
    spikes = []
    for t in range(n_ticks):
        syns[0] = w_exc[t]
        syns[1] = w_inh[t]
        out["refract_timer"].append(int(st[L.S_REFRACT, 0]))
        if core.tick(syns, shifts, rec, spiked):
            spikes.append(t)
        for name, row in rec_series.items():
            out[name].append(int(rec[row, 0]))
        out["v_end"].append(int(st[L.S_V, 0]))
        out["refract_timer_end"].append(int(st[L.S_REFRACT, 0]))
        out["isyn_exc_end"].append(int(st[L.S_ISYN_EXC, 0]))
        out["isyn_inh_end"].append(int(st[L.S_ISYN_INH, 0]))
    return out, spikes


def _run_lif(case: dict) -> tuple[str | None, int]:
    from .core.kernels import lif as L
    n_ticks, _, _, _, words = _neuron_inputs(case)
    core = L.lif_initialise(words, 1)
    consts = _lif_constants(L, core)
    out, spikes = _run_lif_core(case, L, core, {
        "v": L.REC_V, "isyn_exc": L.REC_EXC, "isyn_inh": L.REC_INH})
    return _compare_neuron(case, out, spikes, consts, ("v", "isyn_exc", "isyn_inh")), n_ticks


def _run_lif_cond(case: dict) -> tuple[str | None, int]:
    """IF_cond_exp (tests/golden/README.md §7): isyn = the raw g, gsyn = G = g >> 10,
    extra.i_exc / i_inh = the kernel's own currents (record rows)."""
    from .core.kernels import lif_cond as C
    n_ticks, _, _, _, words = _neuron_inputs(case)
    core = C.lif_cond_initialise(words, 1)
    consts = _lif_constants(C, core)
    consts.update(e_rev_E=int(core.params[C.P_V_REV_E, 0]),
                  e_rev_I=int(core.params[C.P_V_REV_I, 0]), input_shift=C.INPUT_SHIFT)
    names = ("v", "isyn_exc", "isyn_inh", "gsyn_exc", "gsyn_inh")
    out, spikes = _run_lif_core(case, C, core, {
        "v": C.REC_V, "isyn_exc": C.REC_ISYN_EXC, "isyn_inh": C.REC_ISYN_INH,
        "gsyn_exc": C.REC_EXC, "gsyn_inh": C.REC_INH,
        "i_exc": C.REC_I_EXC, "i_inh": C.REC_I_INH})
    return _compare_neuron(case, out, spikes, consts, names), n_ticks


def _run_izk(case: dict) -> tuple[str | None, int]:
    from .core.kernels import izk as Z
    from .core.kernels.exp_synapse import (
        SYN_DECAY_EXC, SYN_DECAY_INH, SYN_INIT_EXC, SYN_INIT_INH,
    )
    n_ticks, w_exc, w_inh, shifts, words = _neuron_inputs(case)
    core = Z.izk_initialise(words, 1)
    p, st, sy = core.params, core.state, core.syn
    consts = {
        "a": int(p[Z.P_A, 0]), "b": int(p[Z.P_B, 0]), "c": int(p[Z.P_C, 0]),
        "d": int(p[Z.P_D, 0]), "v_init": int(st[Z.S_V, 0]), "u_init": int(st[Z.S_U, 0]),
        "i_offset": int(p[Z.P_I_OFFSET, 0]), "this_h_init": int(st[Z.S_THIS_H, 0]),
        "reset_h": int(p[Z.P_RESET_H, 0]), "v_thresh": int(p[Z.P_V_THRESH, 0]),
        "decay_exc": int(sy[SYN_DECAY_EXC, 0]), "init_exc": int(sy[SYN_INIT_EXC, 0]),
        "decay_inh": int(sy[SYN_DECAY_INH, 0]), "init_inh": int(sy[SYN_INIT_INH, 0]),
        "isyn_exc_init": int(st[Z.S_ISYN_EXC, 0]), "isyn_inh_init": int(st[Z.S_ISYN_INH, 0]),
    }
    syns = np.zeros(2, dtype=np.uint16)
    rec = core.new_record()
    spiked = core.new_spiked()
    out = {k: [] for k in ("v", "u", "isyn_exc", "isyn_inh", "this_h", "v_end", "u_end",
                           "this_h_end", "isyn_exc_end", "isyn_inh_end")}
    spikes = []
    for t in range(n_ticks):
        syns[0] = w_exc[t]
        syns[1] = w_inh[t]
        out["this_h"].append(int(st[Z.S_THIS_H, 0]))
        if core.tick(syns, shifts, rec, spiked):
            spikes.append(t)
        out["v"].append(int(rec[Z.REC_V, 0]))
        out["u"].append(int(rec[Z.REC_U, 0]))
        out["isyn_exc"].append(int(rec[Z.REC_EXC, 0]))
        out["isyn_inh"].append(int(rec[Z.REC_INH, 0]))
        out["v_end"].append(int(st[Z.S_V, 0]))
        out["u_end"].append(int(st[Z.S_U, 0]))
        out["this_h_end"].append(int(st[Z.S_THIS_H, 0]))
        out["isyn_exc_end"].append(int(st[Z.S_ISYN_EXC, 0]))
        out["isyn_inh_end"].append(int(st[Z.S_ISYN_INH, 0]))
    return (_compare_neuron(case, out, spikes, consts, ("v", "u", "isyn_exc", "isyn_inh")),
            n_ticks)


def _compare_neuron(case, out, spikes, consts, series_names) -> str | None:
    exp = _req(case, "outputs")
    d = _Diff()
    # constants first: a wrong constant explains every later difference
    d.constants("constants.", consts, _req(exp, "constants"))
    for name in series_names:
        if name in exp:
            d.series(name, out[name], exp[name])
        elif name != "u":
            raise CaseError(f"missing field outputs.{name}")
    d.spikes("spike_ticks", spikes, [int(x) for x in _req(exp, "spike_ticks")])
    for name, values in exp.get("extra", {}).items():
        if name in out:
            d.series("extra." + name, out[name], values)
        else:
            d.missing(f"field extra.{name}: not produced by the kernel")
    return d.first


# ---------------------------------------------------------------------------
# Poisson cases
# ---------------------------------------------------------------------------

def _run_poisson(case: dict) -> tuple[str | None, int]:
    from .core.kernels import poisson as P
    from .core.kernels.fixed import to_signed32
    n_ticks = int(_req(case, "n_ticks"))
    inp = _req(case, "inputs")
    gw = [int(w) for w in _req(inp, "host_global_words")]
    rates = [int(r) for r in _req(inp, "rate_words_u3232")]
    start = int(_req(inp, "start_u3232"))
    duration = int(_req(inp, "duration_u3232"))
    exp = _req(case, "outputs")
    d = _Diff()

    # the host seeding rule, checked against the words the host wrote
    if "numpy_seed" in inp:
        d.field("inputs.kiss_seed_xyzc (from numpy_seed)",
                P.create_mars_kiss_seed(int(inp["numpy_seed"])), gw[10:14])

    # first 64 RNG outputs from the initial seed
    seed0 = np.array(gw[10:14], dtype=np.uint32)
    first64 = np.zeros(64, dtype=np.uint32)
    P.kiss64_fill(seed0, first64)
    d.series("rng_first64", first64, _req(exp, "rng_first64"))

    core = P.poisson_initialise(gw, [[(r, start, duration)] for r in rates])
    d.field("constants.seed_after_init", [int(x) for x in core.seed],
            [int(x) for x in _req(exp, "constants", "seed_after_init")])
    got_src = []
    for i in range(core.n):
        lam = int(P.poisson_rate_per_tick(np.uint64(rates[i]), core.glob[P.G_SECONDS_PER_TICK]))
        if core.src[P.R_IS_FAST, i] == 0:
            regime = "slow"
        elif to_signed32(int(core.src[P.R_SQRT_LAMBDA, i])) > 0:
            regime = "faster"
        else:
            regime = "fast"
        got_src.append({
            "rate_s1615": int(P.rate_u3232_to_s1615(np.uint64(rates[i]))),
            "rate_per_tick_s1615": lam,
            "regime": regime,
            "start_ticks": int(core.src[P.R_START, i]),
            "end_ticks": int(core.src[P.R_END, i]),
            "next_ticks": int(core.src[P.R_NEXT, i]),
            "is_fast_source": int(core.src[P.R_IS_FAST, i]),
            "exp_minus_lambda_u032": int(core.src[P.R_EXP_MINUS_LAMBDA, i]),
            "sqrt_lambda_s1615": to_signed32(int(core.src[P.R_SQRT_LAMBDA, i])),
            "mean_isi_ticks": int(core.src[P.R_MEAN_ISI, i]),
            "time_to_spike_ticks_init": int(core.src[P.R_TIME_TO_SPIKE, i]),
        })
    exp_src = _req(exp, "constants", "sources")
    if len(exp_src) != core.n:
        d.field("constants.sources (count)", core.n, len(exp_src))
    for i, es in enumerate(exp_src[:core.n]):
        es = dict(es)
        if "rate_hz" in es:   # an echo of the input, not a chip value
            got_src[i]["rate_hz"] = float(_req(inp, "rates_hz")[i])
        d.constants(f"constants.sources[{i}].", got_src[i], es)

    counts = np.zeros((core.n, n_ticks), dtype=np.uint32)
    c = core.new_counts()
    for t in range(n_ticks):
        core.tick(t, c)
        counts[:, t] = c
    exp_counts = _req(exp, "counts")
    if len(exp_counts) != core.n:
        d.field("counts (sources)", core.n, len(exp_counts))
    for i in range(min(core.n, len(exp_counts))):
        d.series(f"counts[{i}]", counts[i], exp_counts[i])
    if "total_spikes" in exp:
        d.field("total_spikes", [int(x) for x in counts.sum(axis=1)],
                [int(x) for x in exp["total_spikes"]])
    d.field("constants.seed_end", [int(x) for x in core.seed],
            [int(x) for x in _req(exp, "constants", "seed_end")])
    return d.first, n_ticks


MODEL_EXPANDER = "synapse_expander"


def _run_expander(case: dict) -> tuple[str | None, int]:
    from .core.kernels.synapse_expander import run_golden_case
    return run_golden_case(case)


_RUNNERS = {MODEL_LIF: _run_lif, MODEL_LIF_COND: _run_lif_cond, MODEL_IZK: _run_izk,
            MODEL_POISSON: _run_poisson, MODEL_EXPANDER: _run_expander}
#: what the second number of a PASS line counts, per model (default: ticks)
_UNITS = {MODEL_EXPANDER: "words"}


def run_case(case: dict) -> tuple[str | None, int]:
    """Run one parsed golden case; returns (first difference or None, n_ticks).

    Raises :class:`CaseError` for an unknown model or a malformed case.
    """
    model = case.get("model") if isinstance(case, dict) else None
    runner = _RUNNERS.get(model)
    if runner is None:
        raise CaseError(f"unknown model {model!r}")
    try:
        return runner(case)
    except (KeyError, TypeError, ValueError, IndexError) as e:
        raise CaseError(f"malformed case: {type(e).__name__}: {e}") from e


def case_name(path: Path, root: Path) -> str:
    """``lif/iofs_1p0`` for ``ROOT/lif/iofs_1p0.json``; a file directly in ROOT
    is prefixed with ROOT's own name (``lif/x`` when ROOT is ``.../lif``)."""
    try:
        rel = path.relative_to(root)
    except ValueError:
        rel = Path(path.name)
    if len(rel.parts) == 1 and root.resolve().name:
        rel = Path(root.resolve().name) / rel
    return rel.with_suffix("").as_posix()


def collect(dirs: list[str]) -> tuple[list[tuple[Path, Path]], str | None]:
    """All (root, file) pairs to check, or an error line."""
    files: list[tuple[Path, Path]] = []
    for d in dirs:
        root = Path(d)
        if root.is_file() and root.suffix == ".json":
            files.append((root.parent, root))
            continue
        if not root.is_dir():
            return [], f"golden-check: {d}: no such directory"
        found = sorted(root.rglob("*.json"))
        if not found:
            return [], f"golden-check: {d}: no *.json golden files found"
        files.extend((root, f) for f in found)
    return files, None


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="spinn_emu golden-check",
        description="Run the golden traces (IF_curr_exp, IF_cond_exp, IZK_curr_exp, "
                    "SpikeSourcePoisson) through the emulator's fixed-point kernels and "
                    "compare every output word bit-exactly.")
    parser.add_argument("dirs", nargs="*", metavar="DIR",
                        help="directory searched recursively for *.json golden files "
                             f"(or a single .json file); default {DEFAULT_DIR}")
    args = parser.parse_args(argv)
    if not args.dirs:
        args.dirs = [str(DEFAULT_DIR)]

    files, err = collect(args.dirs)
    if err:
        print(err)
        return 2
    n_pass = n_fail = 0
    for root, path in files:
        name = case_name(path, root)
        try:
            with open(path, encoding="utf-8") as f:
                case = json.load(f)
        except OSError as e:
            print(f"golden-check: {path}: cannot read: {e.strerror or e}")
            return 2
        except (json.JSONDecodeError, UnicodeDecodeError) as e:
            print(f"golden-check: {path}: bad JSON: {e}")
            return 2
        try:
            first, n_ticks = run_case(case)
        except CaseError as e:
            print(f"golden-check: {path}: {e}")
            return 2
        if first is None:
            n_pass += 1
            print(f"PASS {name} ({n_ticks} {_UNITS.get(case.get('model'), 'ticks')})")
        else:
            n_fail += 1
            print(f"FAIL {name}: {first}")
        sys.stdout.flush()
    total = n_pass + n_fail
    if n_fail:
        print(f"golden-check: {n_fail} of {total} cases FAILED, {n_pass} passed")
        return 1
    print(f"golden-check: all {total} cases passed bit-exactly")
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
