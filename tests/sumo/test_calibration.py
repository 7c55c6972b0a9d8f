"""The us101 preset's traffic is congested as the shared NGSIM chunk's is, read by
`trajpred traffic-stats` from both (docs/SUMO.md, "Calibrating against the chunk"). Slow (a few
minutes of SUMO's sublane model): ctest label "slow", outside the default release suite."""
import json
import os
import shutil
import subprocess
import sys

import pytest

SOURCE_DIR = os.environ.get("TRAJPRED_SOURCE_DIR",
                            os.path.dirname(os.path.dirname(os.path.dirname(__file__))))
SCRIPTS = os.path.join(SOURCE_DIR, "scripts", "sumo")
CHUNK = os.path.join(os.environ.get("TRAJPRED_SHARED_DATA_DIR", ""), "ngsim",
                     "us101-0750am-0805am-first65535.csv")

if not (shutil.which("sumo") and shutil.which("netconvert")):
    pytest.skip("SUMO is not installed (Debian: apt-get install sumo sumo-tools)",
                allow_module_level=True)
if not os.path.exists(CHUNK):
    pytest.skip(f"the shared NGSIM chunk is not at {CHUNK}", allow_module_level=True)


def test_the_us101_preset_is_congested_like_the_chunk(tmp_path):
    out = tmp_path / "us101"
    subprocess.run([sys.executable, os.path.join(SCRIPTS, "make_scenario.py"), "--out",
                    str(out), "--seed", "1", "--preset", "us101", "--fcd"],
                   check=True, capture_output=True, text=True, timeout=900)
    stats = tmp_path / "stats.json"
    subprocess.run([os.environ["TRAJPRED_CLI"], "traffic-stats", f"--ngsim={CHUNK}",
                    f"--sumo_fcd={out / 'fcd.xml'}", "--lanes=1-5", "--real_frames=-540",
                    "--sim_frames=900-", "--sim_road_m=760-1400", f"--json={stats}"],
                   check=True, capture_output=True, text=True, timeout=300)
    j = json.loads(stats.read_text())
    real = j["real"]["measures"]["speed_m_s"]
    sim = j["simulated"]["measures"]["speed_m_s"]
    # The simulated median within the chunk's own 5-95 % speed range (9.5-18.3 m/s): the
    # free-flow presets' median (25.4 m/s on the small one) lies above it, a standstill below.
    assert real["p5"] < sim["p50"] < real["p95"], (real, sim)
    # And the distribution no longer apart from the chunk's (free flow: KS 0.92).
    assert j["distances"]["speed_m_s"]["ks"] < 0.5, j["distances"]
