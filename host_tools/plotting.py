"""The project's figures: one small module, host side only (the emulator never
imports matplotlib).

Every figure is drawn the same way: a title naming the network and the run,
labelled axes with units, populations coloured and named in a legend, and
written with :func:`save` (PNG, 150 dpi).  Later figures (V traces, spectra,
arm trajectories, benchmark bars) are added here beside :func:`raster`.

Spikes are given per population as ``(tick, neuron)`` pairs, neuron indices
local to the population (host_tools.application.spikes gives (neuron, time) rows).
"""
from __future__ import annotations

import matplotlib

matplotlib.use("Agg")                     # files only: no display on a board host
import matplotlib.pyplot as plt           # noqa: E402
import numpy as np                        # noqa: E402

#: Colours by population role: excitatory red, inhibitory blue, others in turn.
COLOURS = {"exc": "tab:red", "inh": "tab:blue"}
_OTHERS = ("tab:green", "tab:purple", "tab:orange", "tab:brown", "tab:grey")


def colour(label: str, i: int = 0) -> str:
    return COLOURS.get(label, _OTHERS[i % len(_OTHERS)])


def raster(pops: list[tuple[str, int, list[tuple[int, int]]]], n_ticks: int, *,
           title: str, dt_ms: float = 1.0, bin_ms: float = 5.0):
    """A spike raster above the population rate histogram; returns the figure.

    ``pops``: ``(label, size, spikes)`` per population, drawn in order from the
    bottom up, so the neuron axis is one index over all of them (the first
    population starts at 0).  The rate panel shows each population's mean
    rate per neuron in ``bin_ms`` bins (Hz).
    """
    fig, (ax, ax_rate) = plt.subplots(
        2, 1, sharex=True, figsize=(10, 6.5), gridspec_kw={"height_ratios": [3, 1]},
        layout="constrained")
    t_end = n_ticks * dt_ms
    edges = np.arange(0.0, t_end + bin_ms, bin_ms)
    base = 0
    for i, (label, size, spikes) in enumerate(pops):
        c = colour(label, i)
        s = np.asarray(spikes, dtype=np.int64).reshape(-1, 2)
        t_ms = s[:, 0] * dt_ms
        mean_hz = len(s) / size / (t_end / 1000.0) if size else 0.0
        ax.scatter(t_ms, s[:, 1] + base, s=1.0, c=c, marker="|", linewidths=0.6,
                   rasterized=True, label=f"{label} ({size} neurons, {mean_hz:.1f} Hz)")
        counts, _ = np.histogram(t_ms, bins=edges)
        ax_rate.step(edges[:-1], counts / max(size, 1) / (bin_ms / 1000.0), where="post",
                     color=c, lw=1.0, label=label)
        if i:
            ax.axhline(base - 0.5, color="0.6", lw=0.5)
        base += size
    ax.set_ylim(-0.5, base - 0.5)
    ax.set_ylabel("neuron index")
    ax.legend(loc="upper right", markerscale=8, fontsize="small", framealpha=0.9)
    ax.set_title(title)
    ax_rate.set_xlim(0.0, t_end)
    ax_rate.set_xlabel("time (ms)")
    ax_rate.set_ylabel(f"rate (Hz, {bin_ms:g} ms bins)")
    ax_rate.legend(loc="upper right", fontsize="small")
    return fig


def save(fig, path) -> None:
    """Write ``fig`` as PNG and release it."""
    fig.savefig(path, dpi=150)
    plt.close(fig)


def stability(rows, *, title: str):
    """One column per setting: J's eigenvalues in the complex plane (with the circle of
    the predicted radius) above the population activity around the stimulus.

    ``rows``: dicts with label, eigenvalues, radius (predicted), stimulus_ms, n_ticks,
    spike_times (ms), verdict (str)."""
    n = len(rows)
    fig, axes = plt.subplots(2, n, figsize=(3.2 * n, 6.0), layout="constrained",
                             squeeze=False)
    for k, r in enumerate(rows):
        ax, ax_act = axes[0, k], axes[1, k]
        ev = np.asarray(r["eigenvalues"])
        ax.scatter(ev.real, ev.imag, s=2, c="tab:blue", rasterized=True)
        th = np.linspace(0, 2 * np.pi, 200)
        ax.plot(r["radius"] * np.cos(th), r["radius"] * np.sin(th), "k--", lw=0.7,
                label=f"predicted r = {r['radius']:.2f}")
        ax.axvline(1.0, color="tab:red", lw=0.7, label="Re = 1")
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_title(r["label"], fontsize="small")
        ax.set_xlabel("Re(λ)")
        if k == 0:
            ax.set_ylabel("Im(λ)")
        ax.legend(fontsize="x-small", loc="lower left")
        edges = np.arange(0.0, r["n_ticks"] + 5.0, 5.0)
        counts, _ = np.histogram(np.asarray(r["spike_times"]), bins=edges)
        ax_act.step(edges[:-1], counts, where="post", color="tab:green", lw=1.0)
        ax_act.axvspan(0, r["stimulus_ms"], color="0.9", label="stimulus")
        ax_act.set_title(r["verdict"], fontsize="small")
        ax_act.set_xlabel("time (ms)")
        if k == 0:
            ax_act.set_ylabel("spikes per 5 ms")
    fig.suptitle(title)
    return fig
