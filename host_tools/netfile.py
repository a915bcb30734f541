"""Network files: a :class:`host_tools.network.Network` in TOML (read with the
standard library's tomllib). The format is in docs/network_files.md; an example::

    [network]
    seed = 7

    [[population]]
    label = "in"
    model = "poisson"
    size = 10
    rate = 20.0

    [[population]]
    label = "exc"
    model = "lif"
    size = 100
    params = { tau_m = 20.0, i_offset = { distribution = "uniform", low = 0.0, high = 0.5 } }
    initial = { v = -60.0 }
    record = ["spikes", "v"]          # or { spikes = "all", v = [0, 1, 2] }

    [[projection]]
    pre = "in"
    post = "exc"
    connector = { type = "fixed_probability", p = 0.1 }
    weight = 0.5                      # nA; or a distribution
    delay = 1.0                       # ms
    receptor = "excitatory"

Every error is one line: ``FILE: FIELD: reason`` (:class:`NetworkFileError`).
"""
import tomllib

from host_tools.network import (CONNECTORS, Distribution, Network, NetworkError, Population,
                                Projection)


class NetworkFileError(ValueError):
    """``FILE: FIELD: reason``."""


_POP_KEYS = {"label", "model", "size", "params", "initial", "rate", "spike_times", "record",
             "live_output", "port", "incoming_spike_buffer_size", "live_rates", "max_rate"}
_PROJ_KEYS = {"pre", "post", "connector", "weight", "delay", "receptor", "label"}


def load_network(path):
    """Read ``path`` -> a validated Network (NetworkFileError on any problem)."""
    try:
        with open(path, "rb") as f:
            doc = tomllib.load(f)
    except OSError as e:
        raise NetworkFileError(f"{path}: cannot read: {e.strerror}") from None
    except tomllib.TOMLDecodeError as e:
        raise NetworkFileError(f"{path}: not valid TOML: {e}") from None
    return parse_network(doc, str(path))


def parse_network(doc, name="<network>"):
    """A Network from the parsed TOML document ``doc``."""
    def fail(where, why):
        raise NetworkFileError(f"{name}: {where}: {why}")

    unknown = set(doc) - {"network", "population", "projection"}
    if unknown:
        fail(sorted(unknown)[0], "unknown table (expected [network], [[population]], "
                                 "[[projection]])")
    head = doc.get("network", {})
    for k in head:
        if k not in ("seed", "timestep_ms"):
            fail(f"network.{k}", "unknown field (expected seed, timestep_ms)")
    net = Network(seed=_typed(head.get("seed", 1), int, "network.seed", fail),
                  timestep_ms=float(_typed(head.get("timestep_ms", 1.0), (int, float),
                                           "network.timestep_ms", fail)))
    pops = doc.get("population", [])
    if not isinstance(pops, list) or not pops:
        fail("population", "at least one [[population]] is needed")
    for k, p in enumerate(pops):
        where = f"population[{k}]"
        _fields(p, _POP_KEYS, ("label", "model", "size"), where, fail)
        try:
            net.populations.append(Population(
                label=_typed(p["label"], str, f"{where}.label", fail),
                model=_typed(p["model"], str, f"{where}.model", fail),
                size=_typed(p["size"], int, f"{where}.size", fail),
                params={n: _value(v, f"{where}.params.{n}", fail)
                        for n, v in _typed(p.get("params", {}), dict, f"{where}.params",
                                           fail).items()},
                initial={n: _value(v, f"{where}.initial.{n}", fail)
                         for n, v in _typed(p.get("initial", {}), dict, f"{where}.initial",
                                            fail).items()},
                rate=_value(p.get("rate", 0.0), f"{where}.rate", fail),
                spike_times=p.get("spike_times"),
                record=_record(p.get("record", {}), f"{where}.record", fail),
                live_output=_typed(p.get("live_output", False), bool, f"{where}.live_output",
                                   fail),
                port=p.get("port"),
                incoming_spike_buffer_size=p.get("incoming_spike_buffer_size", 256),
                live_rates=_typed(p.get("live_rates", False), bool, f"{where}.live_rates", fail),
                max_rate=(None if p.get("max_rate") is None else
                          float(_typed(p["max_rate"], (int, float), f"{where}.max_rate", fail)))))
        except NetworkError as e:
            fail(where, str(e))
    for k, pr in enumerate(doc.get("projection", [])):
        where = f"projection[{k}]"
        _fields(pr, _PROJ_KEYS, ("pre", "post", "connector"), where, fail)
        net.projections.append(Projection(
            pre=_typed(pr["pre"], str, f"{where}.pre", fail),
            post=_typed(pr["post"], str, f"{where}.post", fail),
            connector=_connector(pr["connector"], f"{where}.connector", fail),
            weight=_value(pr.get("weight", 0.0), f"{where}.weight", fail),
            delay=_value(pr.get("delay", 1.0), f"{where}.delay", fail),
            receptor=_typed(pr.get("receptor", "excitatory"), str, f"{where}.receptor", fail),
            label=pr.get("label")))
    try:
        return net.validate()
    except NetworkError as e:
        raise NetworkFileError(f"{name}: {e}") from None


def _fields(table, known, required, where, fail):
    """Unknown fields and missing required ones of a [[population]] / [[projection]]."""
    if not isinstance(table, dict):
        fail(where, "expected a table")
    for key in table:
        if key not in known:
            fail(f"{where}.{key}", f"unknown field (expected {', '.join(sorted(known))})")
    for key in required:
        if key not in table:
            fail(where, f"missing {key}")


def _typed(v, t, where, fail):
    if isinstance(v, bool) and t in (int, (int, float)):
        fail(where, f"expected a number, not {v!r}")
    if not isinstance(v, t):
        want = {str: "a string", int: "an integer", dict: "a table", bool: "true or false"}
        fail(where, f"expected {want.get(t, 'a number')}, not {v!r}")
    return v


def _value(v, where, fail):
    """A number, a list of numbers or a {distribution = ...} table."""
    if isinstance(v, dict):
        d = dict(v)
        name = d.pop("distribution", None)
        if name is None:
            fail(where, "a table value needs distribution = \"uniform\" | \"normal\" | ...")
        for k, x in d.items():
            _typed(x, (int, float), f"{where}.{k}", fail)
        try:
            return Distribution(name, d)
        except NetworkError as e:
            fail(where, str(e))
    if isinstance(v, list):
        for i, x in enumerate(v):
            _typed(x, (int, float), f"{where}[{i}]", fail)
        return [float(x) for x in v]
    return float(_typed(v, (int, float), where, fail))


def _record(v, where, fail):
    if isinstance(v, list):
        return {_typed(x, str, where, fail): "all" for x in v}
    out = {}
    for var, sel in _typed(v, dict, where, fail).items():
        if sel != "all" and not (isinstance(sel, list) and all(
                isinstance(i, int) and not isinstance(i, bool) for i in sel)):
            fail(f"{where}.{var}", "expected \"all\" or a list of neuron ids")
        out[var] = sel
    return out


def _connector(v, where, fail):
    if isinstance(v, str):
        v = {"type": v}
    d = dict(_typed(v, dict, where, fail))
    kind = d.pop("type", None)
    cls = CONNECTORS.get(kind)
    if cls is None:
        fail(f"{where}.type", f"{kind!r} is not one of {', '.join(CONNECTORS)}")
    if kind == "from_list":
        conns = d.pop("connections", None)
        if not isinstance(conns, list):
            fail(f"{where}.connections", "from_list needs connections = [[pre, post], ...]")
        d["conns"] = tuple(tuple(c) for c in conns)
    try:
        return cls(**d)
    except TypeError:
        fail(where, f"{kind} takes {', '.join(cls.__dataclass_fields__) or 'no fields'}, "
                    f"not {', '.join(sorted(d))}")
    except NetworkError as e:
        fail(where, str(e))
