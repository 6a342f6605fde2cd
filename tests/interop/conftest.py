"""Interop tests against independent peers: Eclipse Cyclone DDS (Python binding) on loopback, and
the bag readers mcap-ros2-support and rosbags.

Every test gets its own ROS_DOMAIN_ID, so tests never hear each other. Run them inside a network
namespace with only loopback up (tests/run does that).
"""
import json
import os
import random
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
_cfg = Path(tempfile.gettempdir()) / 'nerfpush-cyclonedds-lo.xml'
_cfg.write_text(
    """<?xml version="1.0" encoding="UTF-8"?>
<CycloneDDS xmlns="https://cdds.io/config">
  <Domain Id="any">
    <General>
      <Interfaces><NetworkInterface name="lo"/></Interfaces>
      <AllowMulticast>false</AllowMulticast>
    </General>
    <Discovery>
      <ParticipantIndex>auto</ParticipantIndex>
      <MaxAutoParticipantIndex>40</MaxAutoParticipantIndex>
      <Peers><Peer Address="127.0.0.1"/></Peers>
    </Discovery>
  </Domain>
</CycloneDDS>
"""
)
os.environ['CYCLONEDDS_URI'] = f'file://{_cfg}'


def nerfpush_bin() -> str:
    path = os.environ.get('NERFPUSH_BIN', str(ROOT / 'target' / 'debug' / 'nerfpush'))
    if not Path(path).exists():
        pytest.fail(f'{path} not built: run cargo build first (tests/run does)')
    return path


class Procs:
    """Starts nerfpush processes on the test's domain and ends them after the test."""

    def __init__(self, domain: int):
        self.domain = domain
        self.procs = []

    def env(self):
        env = dict(os.environ)
        env['ROS_DOMAIN_ID'] = str(self.domain)
        env.pop('ROS_AUTOMATIC_DISCOVERY_RANGE', None)
        env.setdefault('RUST_LOG', 'warn')
        return env

    def start(self, *args, **kw):
        """Starts `nerfpush ARGS`; stdout is a pipe, stderr goes to a file (`stderr_of(p)`), so a
        chatty process never blocks on a full pipe."""
        err = tempfile.NamedTemporaryFile('w+', prefix='nerfpush-stderr-', delete=False)
        p = subprocess.Popen([nerfpush_bin(), *args], env=self.env(), stdout=subprocess.PIPE, stderr=err, text=True, **kw)
        p.stderr_path = err.name
        self.procs.append(p)
        return p

    def run(self, *args, timeout=60):
        return subprocess.run([nerfpush_bin(), *args], env=self.env(), capture_output=True, text=True, timeout=timeout)

    def stop(self):
        for p in self.procs:
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
        for p in self.procs:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


@pytest.fixture
def domain():
    return random.randint(1, 200)


@pytest.fixture
def procs(domain):
    p = Procs(domain)
    yield p
    p.stop()


def stderr_of(p) -> str:
    return Path(p.stderr_path).read_text()


def wait_for(pred, timeout, step=0.05):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        v = pred()
        if v:
            return v
        time.sleep(step)
    return pred()


def json_lines(text):
    return [json.loads(line) for line in text.splitlines() if line.strip().startswith('{')]
