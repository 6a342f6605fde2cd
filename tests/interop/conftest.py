"""Interop tests against independent peers: Eclipse Cyclone DDS (Python binding) on loopback, ROS 2
Jazzy's rclpy on rmw_fastrtps_cpp (the `ros` fixture), and the bag readers mcap-ros2-support and
rosbags.

Every test gets its own ROS_DOMAIN_ID, leased for as long as its processes may live (`lease_domain`),
so tests never hear each other. Run them inside a network namespace with only loopback up
(tests/run does that).
"""
import fcntl
import json
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

# A run started in the background of a non-interactive shell (`tests/run &`, nohup, some CI
# runners) inherits SIGINT ignored, and so would every process the tests start: Python keeps an
# inherited SIG_IGN, so `ros2 launch` never heard the Ctrl-C the tests send it (three full runs
# failed so, the launch killed after 90 s) and `ros2 topic hz` would never stop. A user's terminal
# gives them the default; so do the tests: a caught signal is reset to the default in a child.
if signal.getsignal(signal.SIGINT) == signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)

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


def node_bin(name: str) -> str:
    """A node binary (panda_sim, mppi, recorder, ...), built beside `nerfpush`."""
    path = Path(nerfpush_bin()).with_name(name)
    if not path.exists():
        pytest.fail(f'{path} not built: cargo build --workspace --bins (tests/run does)')
    return str(path)


# What rclpy needs in the environment (../shared/ROS2_FROM_PIP.md): set in this process when the
# `ros` fixture first runs, and kept from the node processes, which need none of it.
VENV = Path(sys.prefix)
ROS_ENV = {
    'LD_LIBRARY_PATH': f"{VENV / 'lib'}",
    'AMENT_PREFIX_PATH': str(VENV),
    'RMW_IMPLEMENTATION': 'rmw_fastrtps_cpp',
}
_ORIGINAL_ENV = {k: os.environ.get(k) for k in ROS_ENV}


class Procs:
    """Starts nerfpush processes on the test's domain and ends them after the test."""

    def __init__(self, domain: int):
        self.domain = domain
        self.procs = []

    def env(self):
        env = dict(os.environ)
        for k, v in _ORIGINAL_ENV.items():
            if v is None:
                env.pop(k, None)
            else:
                env[k] = v
        env['ROS_DOMAIN_ID'] = str(self.domain)
        env.pop('ROS_AUTOMATIC_DISCOVERY_RANGE', None)
        env.setdefault('RUST_LOG', 'warn')
        return env

    def start(self, *args, **kw):
        """Starts `nerfpush ARGS`; stdout is a pipe, stderr goes to a file (`stderr_of(p)`), so a
        chatty process never blocks on a full pipe."""
        return self.start_bin(nerfpush_bin(), *args, **kw)

    def start_node(self, name, *args, **kw):
        """Starts node binary `name` (`panda_sim`, `recorder`, ...) with ARGS, as `start` does."""
        return self.start_bin(node_bin(name), *args, **kw)

    def start_bin(self, path, *args, env=None, **kw):
        err = tempfile.NamedTemporaryFile('w+', prefix='nerfpush-stderr-', delete=False)
        p = subprocess.Popen([path, *args], env={**self.env(), **(env or {})}, stdout=subprocess.PIPE, stderr=err, text=True, **kw)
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
                # `nerfpush launch` stops its nodes one by one (up to 10 s each) before it exits.
                p.wait(timeout=60)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


# ROS 2 documents domain ids 0-101 on Linux: above 101 the discovery ports fall into the kernel's
# ephemeral range, where another socket may hold them. The Rust tests lease 1-60 (graph::domains,
# the same lock files), these tests 61-101; 0 is a user's default and left alone.
PYTHON_DOMAINS = range(61, 102)
_LOCKS = Path(tempfile.gettempdir()) / 'nerfpush-domains'


class DomainLease:
    """`count` consecutive domain ids, held (a flock on $TMPDIR/nerfpush-domains/ID.lock, as
    graph::domains::DomainLease takes it) until `release()`. Among free ids the least recently
    leased is taken, so an id comes back only after every other one was used."""

    def __init__(self, count=1, ids=PYTHON_DOMAINS, wait=120.0):
        _LOCKS.mkdir(exist_ok=True)
        deadline = time.monotonic() + wait
        starts = list(ids)[:len(ids) - count + 1]
        while True:
            def last(s):
                try:
                    return (os.stat(_LOCKS / f'{s}.lock').st_mtime, s)
                except FileNotFoundError:
                    return (0.0, s)
            for s in sorted(starts, key=last):
                files = self._try(s, count)
                if files:
                    self.id, self.ids, self._files = s, range(s, s + count), files
                    return
            if time.monotonic() > deadline:
                raise RuntimeError(f'no {count} free domain id(s) in {ids} after {wait:.0f} s (locks in {_LOCKS})')
            time.sleep(0.1)

    @staticmethod
    def _try(start, count):
        files = []
        for d in range(start, start + count):
            f = open(_LOCKS / f'{d}.lock', 'a')
            try:
                fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                f.close()
                for g in files:
                    g.close()
                return None
            os.utime(f.name)
            files.append(f)
        return files

    def release(self):
        for f in self._files:
            f.close()
        self._files = []


@pytest.fixture
def domain():
    lease = DomainLease()
    yield lease.id
    lease.release()


@pytest.fixture(scope='module')
def module_domain():
    """A domain for a module's shared graph, leased until the module's tests are done."""
    lease = DomainLease()
    yield lease.id
    lease.release()


@pytest.fixture
def procs(domain):
    p = Procs(domain)
    yield p
    p.stop()


class Ros:
    """An rclpy node on the test's domain, with an executor to spin it."""

    def __init__(self, domain: int):
        # Prepended: the venv's start-up has put the wheels' vendored-library dirs (*.libs) on
        # LD_LIBRARY_PATH already, and every rclpy child process needs them too.
        for k, v in ROS_ENV.items():
            old = os.environ.get(k)
            if k == 'LD_LIBRARY_PATH' and old:
                v = old if v in old.split(':') else f'{v}:{old}'
            os.environ[k] = v
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        self.rclpy = rclpy
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = rclpy.create_node('interop_peer', context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def spin_until(self, pred, timeout):
        """Spins until `pred()` is true or `timeout` seconds pass; returns `pred()`."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            v = pred()
            if v:
                return v
            self.executor.spin_once(timeout_sec=0.05)
        return pred()

    def spin_for(self, seconds):
        self.spin_until(lambda: False, seconds)

    def collect(self, msg_type, topic, qos=10):
        """Subscribes to `topic`; the messages land in the returned list."""
        got = []
        self.node.create_subscription(msg_type, topic, got.append, qos)
        return got

    def call(self, srv_type, name, request, timeout=20):
        client = self.node.create_client(srv_type, name)
        assert self.spin_until(client.service_is_ready, timeout), f'no service {name}'
        future = client.call_async(request)
        assert self.spin_until(future.done, timeout), f'{name} did not answer'
        return future.result()

    def set_parameter(self, node, name, value, timeout=20):
        """What `ros2 param set NODE NAME VALUE` does: `value` an rcl_interfaces ParameterValue;
        returns the SetParametersResult (successful, reason)."""
        from rcl_interfaces.msg import Parameter
        from rcl_interfaces.srv import SetParameters
        req = SetParameters.Request(parameters=[Parameter(name=name, value=value)])
        return self.call(SetParameters, f'{node}/set_parameters', req, timeout).results[0]

    def close(self):
        self.executor.shutdown()
        self.node.destroy_node()
        self.rclpy.shutdown(context=self.context)


@pytest.fixture
def ros(domain):
    """rclpy (Jazzy, rmw_fastrtps_cpp) on the test's domain."""
    r = Ros(domain)
    yield r
    r.close()


def stderr_of(p) -> str:
    return Path(p.stderr_path).read_text()


def loud_lines(text):
    """The WARN and ERROR lines of a process's log output (tracing's format)."""
    return [line for line in text.splitlines() if re.search(r'\s(WARN|ERROR)\s', line)]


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
