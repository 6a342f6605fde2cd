"""The byte-exact CDR vectors the Rust tests check are what rosbags' encoder produces today."""
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_vectors_agree_with_rosbags():
    script = ROOT / 'msgs' / 'tests' / 'data' / 'make_cdr_vectors.py'
    r = subprocess.run([sys.executable, str(script), '--check'], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
