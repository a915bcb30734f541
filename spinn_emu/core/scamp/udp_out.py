"""eth_send_msg's hot path: a tick's live-output packets sent from compiled code.

A live gatherer on the Ethernet chip sends each tick's EIEIO packets through a
stripping IP tag (protocols §5.6): bare datagrams to one address. In Python each
was a ``sendto`` call and a dozen attribute lookups (most of a tick's send is the
kernel's, but the Python per packet was ~5-10 us; docs/performance.md §10).
:func:`send_packets` takes the packed bytes and their ends and calls libc's
``sendto`` for each, with ``MSG_DONTWAIT`` (the socket is non-blocking anyway: a
full send buffer loses the packet, as ``Ethernet._send`` does), from one compiled
call.

The symbol ``sendto`` is left for the JIT to resolve in the process (libc), so the
function is cached on disk like the rest.
"""
import socket
import struct

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.core import cgutils
from numba.extending import intrinsic

MSG_DONTWAIT = 0x40
SOCKADDR_IN_BYTES = 16


@intrinsic
def _sendto(typingctx, fd, data, start, end, addr):
    """libc ``sendto(fd, &data[start], end - start, MSG_DONTWAIT, addr, 16)``."""
    if not (isinstance(data, types.Array) and isinstance(addr, types.Array)):
        return None

    def codegen(context, builder, sig, args):
        i8p = ir.IntType(8).as_pointer()
        i32, i64 = ir.IntType(32), ir.IntType(64)
        buf = context.make_array(sig.args[1])(context, builder, args[1])
        sa = context.make_array(sig.args[4])(context, builder, args[4])
        fn = cgutils.get_or_insert_function(
            builder.module, ir.FunctionType(i64, [i32, i8p, i64, i32, i8p, i32]), "sendto")
        return builder.call(fn, [builder.trunc(args[0], i32),
                                 builder.gep(builder.bitcast(buf.data, i8p), [args[2]]),
                                 builder.sub(args[3], args[2]), ir.Constant(i32, MSG_DONTWAIT),
                                 builder.bitcast(sa.data, i8p),
                                 ir.Constant(i32, SOCKADDR_IN_BYTES)])

    return types.int64(types.int64, data, types.int64, types.int64, addr), codegen


@njit(cache=True)
def send_packets(fd, raw, ends, n, addr):
    """Send the datagrams ``raw[ends[i - 1]:ends[i]]`` (from 0 for the first), i < n,
    from socket ``fd`` to ``addr`` (:func:`sockaddr_in`). Returns how many failed."""
    failed = 0
    a = 0
    for i in range(n):
        if _sendto(fd, raw, a, ends[i], addr) < 0:
            failed += 1
        a = ends[i]
    return failed


def packed_datas(raw, ends, n):
    """The packets ``raw[ends[i - 1]:ends[i]]`` (from 0 for the first), i < n, as bytes
    (for the paths that send them one by one)."""
    b = raw[:ends[n - 1]].tobytes() if n else b""
    starts = [0] + ends[:n - 1].tolist()
    return [b[a:z] for a, z in zip(starts, ends[:n].tolist())]


def sockaddr_in(ip, port):
    """struct sockaddr_in for ``ip`` (dotted quad) and ``port``, as uint8[16]."""
    return np.frombuffer(struct.pack("=H", socket.AF_INET) + struct.pack("!H", port)
                         + socket.inet_aton(ip) + bytes(8), np.uint8).copy()


def warm_up():
    """Load the compiled call now (numba's cache), not in a real-time tick: a send from
    a closed descriptor, which fails."""
    send_packets(-1, np.zeros(1, np.uint8), np.ones(1, np.int64), 1, sockaddr_in("0.0.0.0", 0))
