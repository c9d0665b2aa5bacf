"""The batched runner's memo of cos and sin (fmus/native/qt_model.h qt_cossin): a value it
gives is libm's for the argument's bits, whatever the memo held before (a signed zero, a NaN
payload, an argument hashed to the same slot); libm's sincos, which gcc makes of a twin's
cos(x), sin(x) and the memo calls by name, gives Python's math.cos and math.sin (libm's cos
and sin) bit for bit on every kind of double; and worlds of one lane group that share the
memo with others of other target phases, frequencies and ψd each equal their run alone."""

from __future__ import annotations

import shutil
import subprocess

import numpy as np
import pytest

from quadtrack.fmus.native.build import HERE
from quadtrack.orchestration.cosim import System
from quadtrack.orchestration.cosim import batch as B
from quadtrack.paths import SYSTEMS_DIR

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None,
                                reason="gcc is not on PATH: the batched runner is C")

#: random bit patterns (every exponent, NaN payloads and subnormals among them), random
#: arguments of the models' range, and the arguments around libm's branch points
RANDOM = 200_000

CHECK = r"""
#include "qt_model.h"

static uint64_t bits_of(double x) { uint64_t b; memcpy(&b, &x, sizeof b); return b; }
static double of_bits(uint64_t b) { double x; memcpy(&x, &b, sizeof x); return x; }
static uint64_t state = 0x2545f4914f6cdd1dULL;
static uint64_t next(void) /* xorshift64 */
{
    state ^= state << 13; state ^= state >> 7; state ^= state << 17; return state;
}

static QtMemo memo;
/* through pointers: libm's sin and cos called apart, as Python's math calls them */
static double (*volatile sin_of)(double) = sin, (*volatile cos_of)(double) = cos;
static long checked, sincos_differs, memo_differs;

static void check(double x)
{
    double s, c, ms, mc;
    const double ref_s = sin_of(x), ref_c = cos_of(x);
    volatile double arg = x; /* not folded at compile time */
    int k;
    __builtin_sincos(arg, &s, &c);
    sincos_differs += bits_of(s) != bits_of(ref_s) || bits_of(c) != bits_of(ref_c);
    for (k = 0; k < 2; k++) { /* a miss, then a hit */
        qt_cossin(&memo, arg, &mc, &ms);
        memo_differs += bits_of(ms) != bits_of(ref_s) || bits_of(mc) != bits_of(ref_c);
    }
    checked++;
}

int main(void)
{
    static const double special[] = {0.0, -0.0, 1e-320, -1e-320, 4.9e-324, 2.2250738585072014e-308,
        0x1p-27, -0x1p-27, 0x1p-26, 0x1.fffffffffffffp-28, 0x1p-1022, 0.855469, 2.426265,
        1.5707963267948966, 3.141592653589793, 105414350.0, 105414351.0, 1e22, 1e300,
        1.7976931348623157e308, -1.7976931348623157e308};
    const uint64_t odd[] = {0x7ff0000000000000ULL, 0xfff0000000000000ULL, 0x7ff8000000000000ULL,
                            0xfff8000000000001ULL, 0x7ff0000000000001ULL, 0x7ff4000000abcdefULL};
    size_t k;
    long n;
    qt_memo_init(&memo);
    check(-0.0); /* the slot of +0.0's key is filled: -0.0 is another key */
    for (k = 0; k < sizeof special / sizeof special[0]; k++) {
        check(special[k]);
        check(-special[k]);
        check(nextafter(special[k], 0.0));
        check(nextafter(special[k], INFINITY));
    }
    for (k = 0; k < sizeof odd / sizeof odd[0]; k++) check(of_bits(odd[k]));
    for (n = 0; n < NRANDOM; n++) {
        check(of_bits(next()));                                      /* any double */
        check(((double)(next() >> 11) * 0x1p-53 - 0.5) * 20.0);      /* [-10, 10) rad */
        check(((double)(next() >> 11) * 0x1p-53 - 0.5) * 3.2);       /* attitudes */
    }
    printf("%ld %ld %ld\n", checked, sincos_differs, memo_differs);
    return 0;
}
"""


def test_the_memo_and_sincos_are_libms_sin_and_cos_bit_for_bit(tmp_path):
    """Every argument kind: ±0 (each its own key), subnormals, libm's branch points and their
    neighbours, huge arguments (the long reduction), ±inf, NaNs of several payloads, 600 000
    random ones; libm's sincos and the memo (a miss, then a hit) give libm's cos and sin
    called apart, every bit."""
    src, exe = tmp_path / "check.c", tmp_path / "check"
    src.write_text(CHECK)
    built = subprocess.run(["gcc", *B.flags(), f"-DNRANDOM={RANDOM}", f"-I{HERE}", "-o",
                            str(exe), str(src), "-lm"], capture_output=True, text=True)
    assert built.returncode == 0 and built.stderr == "", built.stderr
    checked, sincos_differs, memo_differs = map(int, subprocess.run(
        [str(exe)], check=True, capture_output=True, text=True).stdout.split())
    assert checked == 1 + 21 * 4 + 6 + 3 * RANDOM
    assert (sincos_differs, memo_differs) == (0, 0)


#: four worlds of one lane group (batch.LANES = 4), each of its own target phase or
#: frequency and ψd, so that the memo they share holds arguments of the others
SHARED = [{},
          {"TargetTrajectory.y_phase": 0.3, "APFPCPositionController.psi_ref": 0.2},
          {"TargetTrajectory.y_freq": 0.7, "APFPCPositionController.psi_ref": -0.2},
          {"TargetTrajectory.x_amp": 0.3, "TargetTrajectory.x_freq": 0.4,
           "PaperDisturbance.scale": 1.5}]


def test_worlds_sharing_the_memo_are_each_their_world_alone(batch_library, twins_dir):
    """0.5 s at 1 ms in one lane group: each world's record equals its run alone (a call of
    its own, a memo of its own), every bit (signed zeros too), and the worlds differ: the
    memo gave each its own cos and sin."""
    assert B.LANES == len(SHARED)
    system = System.load(SYSTEMS_DIR / "pcstsm-native-all.ssd", fmu_dir=twins_dir)
    run = dict(stop_time=0.5, step=1e-3, output_interval=0.01, library=batch_library,
               hand_back=False)
    grouped = B.run_batch(system, SHARED, threads=1, **run)
    assert grouped.engine == "batch" and grouped.handed == []
    records = []
    for i, sample in enumerate(SHARED):
        alone = B.run_batch(system, [sample], lanes=False, **run)
        mine = np.ascontiguousarray(grouped.outcomes[i].data)
        np.testing.assert_array_equal(mine.view(np.uint64),
                                      np.ascontiguousarray(alone.outcomes[0].data).view(
                                          np.uint64))
        records.append(mine)
    for a in range(len(records)):
        for b in range(a):
            assert not np.array_equal(records[a], records[b])
