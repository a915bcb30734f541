"""Unmodified sPyNNaker 7.4.1 live I/O: a SpikeInjector driven by
SpynnakerLiveSpikesConnection, its spikes through IF_curr_exp, and that population's
live output received by the same connection. Prints one JSON line."""
import json
import threading
import time

import pyNN.spiNNaker as sim

SEND = [(0.3, [0]), (0.6, [1]), (0.9, [0, 1])]       # (s after start, injector ids)

received = []
lock = threading.Lock()


def on_start(label, conn):
    def go():
        t0 = time.time()
        for at, ids in SEND:
            time.sleep(max(0.0, at - (time.time() - t0)))
            conn.send_spikes("inj", ids)
    threading.Thread(target=go, daemon=True).start()


def on_spikes(label, t, ids):
    with lock:
        received.extend((int(t), int(i)) for i in ids)


conn = sim.external_devices.SpynnakerLiveSpikesConnection(
    receive_labels=["pop"], send_labels=["inj"], local_port=None)
conn.add_start_resume_callback("inj", on_start)
conn.add_receive_callback("pop", on_spikes)

sim.setup(timestep=1.0)
inj = sim.Population(2, sim.external_devices.SpikeInjector(
    database_notify_port_num=conn.local_port), label="inj")
pop = sim.Population(2, sim.IF_curr_exp(), label="pop")
sim.Projection(inj, pop, sim.OneToOneConnector(), sim.StaticSynapse(weight=8.0, delay=1.0))
sim.external_devices.activate_live_output_for(pop, database_notify_port_num=conn.local_port)
pop.record("spikes")
sim.run(1500)
seg = pop.get_data("spikes").segments[0]
recorded = [[float(t) for t in st.magnitude] for st in seg.spiketrains]
sim.end()
conn.close()
with lock:
    live = sorted(received)
print("RESULT " + json.dumps({"recorded": recorded, "live": live}))
