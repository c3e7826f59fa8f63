"""Side by side: PyGeM's FFD against crusher.pygem.FFD and crusher.Lattice.deform (cpu in f64,
gpu), on the same random points inside the box, 100k and 1M, 4x4x4 and 10x10x10 lattices. Run by
benches/pygem-peer.sh, which installs both; prints a markdown table.

    python3 benches/pygem_peer.py [REPEATS]

Times are medians of REPEATS calls after one warm-up, PyGeM's and crusher's calls interleaved;
"kernel" is crusher's f64 kernel alone on the same points, into an output allocated once, so
"overhead" is what a call from Python adds to it: crusher.pygem.FFD's (a new result array; no
conversion or copy) and Lattice.deform's with out= (nothing allocated), each measured in turn
with the kernel, back to back.
"""

import statistics
import sys
import time

import numpy as np
import pygem

import crusher
from crusher.pygem import FFD as CrusherFFD


def median_seconds(call, repeats):
    call()
    times = []
    for _ in range(repeats):
        started = time.perf_counter()
        call()
        times.append(time.perf_counter() - started)
    return statistics.median(times)


def interleaved_medians(calls, repeats):
    """The median seconds of each call, timed in turn round after round (after one warm-up
    round), so that a slow phase of the host falls on every call alike."""
    for call in calls:
        call()
    times = [[] for _ in calls]
    for _ in range(repeats):
        for call, spent in zip(calls, times):
            started = time.perf_counter()
            call()
            spent.append(time.perf_counter() - started)
    return [statistics.median(spent) for spent in times]


def configure(ffd, dims, rng):
    ffd.box_origin = np.array([-0.1, 0.05, 0.0])
    ffd.box_length = np.array([1.2, 0.9, 1.1])
    ffd.rot_angle = np.array([10.0, -5.0, 20.0])
    for mu in (ffd.array_mu_x, ffd.array_mu_y, ffd.array_mu_z):
        mu[...] = rng.uniform(-0.15, 0.15, dims)


def main():
    repeats = int(sys.argv[1]) if len(sys.argv) > 1 else 5
    print(f"numpy {np.__version__}, PyGeM from {pygem.__file__}, crusher {crusher.__version__}")
    print("| lattice | points | PyGeM FFD | crusher.pygem.FFD | speed-up | Lattice.deform cpu | "
          "gpu (lavapipe) | crusher.pygem.FFD back to back | crusher kernel | call overhead: FFD, "
          "deform(out=) | "
          "max error / diagonal |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for dims in ([4, 4, 4], [10, 10, 10]):
        for n in (100_000, 1_000_000):
            rng = np.random.default_rng(7)
            reference, ours = pygem.FFD(dims), CrusherFFD(dims)
            configure(reference, dims, np.random.default_rng(11))
            configure(ours, dims, np.random.default_rng(11))
            # Every point inside the box, as a shape-optimisation mesh in its lattice is: PyGeM
            # deforms only those (and is fastest with few), crusher every point alike.
            points = reference.inverse_psi(rng.uniform(0.0, 1.0, size=(n, 3))) + reference.box_origin
            # PyGeM is slow on big lattices: fewer repeats where one call takes seconds.
            slow = 1 if dims[0] > 4 and n > 100_000 else repeats
            expected = reference(points)
            got = ours(points)
            diagonal = np.linalg.norm(ours.box_length)
            error = np.abs(got - expected).max() / diagonal
            native = ours._lattice()
            t_pygem, t_ours, t_lattice = interleaved_medians(
                [lambda: reference(points), lambda: ours(points),
                 lambda: native.deform(points, "cpu", "exact")], slow)
            try:
                t_gpu = median_seconds(lambda: native.deform(points, "gpu", "exact"), 3)
                gpu = f"{t_gpu * 1e3:.1f} ms"
            except ValueError as e:
                gpu = f"n/a ({e})"
            # The call from Python and the kernel alone, in turn: the overhead's two sides.
            # Lattice.deform into a reused buffer (out=) as well: no allocation at all.
            called, into, kernel = [], [], []
            buffer = np.empty_like(points)
            for _ in range(repeats):
                called.append(median_seconds(lambda: ours(points), 1))
                into.append(median_seconds(lambda: native.deform(points, "cpu", "exact", buffer), 1))
                kernel.append(native.kernel_seconds(points, 1))
            t_called, t_into = statistics.median(called), statistics.median(into)
            t_kernel = statistics.median(kernel)
            print(f"| {'x'.join(map(str, dims))} | {n:,} | {t_pygem * 1e3:.1f} ms "
                  f"({n / t_pygem / 1e6:.2f} M/s) | {t_ours * 1e3:.2f} ms "
                  f"({n / t_ours / 1e6:.1f} M/s) | **{t_pygem / t_ours:.0f}x** | "
                  f"{t_lattice * 1e3:.2f} ms | {gpu} | {t_called * 1e3:.2f} ms "
                  f"(**{t_pygem / t_called:.0f}x**) | {t_kernel * 1e3:.2f} ms | "
                  f"{(t_called / t_kernel - 1) * 100:+.1f}%, {(t_into / t_kernel - 1) * 100:+.1f}% | "
                  f"{error:.1e} |")
            sys.stdout.flush()


if __name__ == "__main__":
    main()
