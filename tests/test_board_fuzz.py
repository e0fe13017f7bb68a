"""Fuzz the board's receiver and command layer on the host (ASan + UBSan build of the real
core): valid authenticated frames mutated by bit flips, slipped (inserted, dropped,
duplicated) bytes, truncation, splices with the previous frame and CRC-valid forgeries.
Not one corrupted command may be executed. Bounded in CI; ``ALM_FUZZ_FRAMES=10000000``
runs the long campaign by hand (the numbers are in the printed summary)."""

import os
import re
import subprocess
from pathlib import Path

FIRMWARE = Path(__file__).resolve().parents[1] / "firmware"


def test_mutated_and_slipped_frames_never_execute_a_corrupted_command():
    build = subprocess.run(["bash", str(FIRMWARE / "build.sh"), "fuzz"], capture_output=True, text=True)
    assert build.returncode == 0, build.stderr
    frames = int(os.environ.get("ALM_FUZZ_FRAMES", "300000"))
    env = dict(os.environ, FUZZ_SECONDS=os.environ.get("ALM_FUZZ_SECONDS", "60"))
    run = subprocess.run([str(FIRMWARE / "build" / "host" / "fuzz_frames"), str(frames), "3"],
                         capture_output=True, text=True, env=env, timeout=4 * 3600)
    print(run.stdout[-2000:])
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    m = re.search(r"fuzz: (\d+) mutated frames in [\d.]+ s, (\d+) accepted corrupted, (\d+) refused", run.stdout)
    done, accepted, refused = map(int, m.groups())
    assert accepted == 0
    assert done >= min(frames, 100_000)
    assert refused >= done // 100  # the forgeries did reach the MAC check and were refused
