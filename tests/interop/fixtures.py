"""CI-sized models the graph tests run on, made with the CLI as a user makes them and cached in
target/test-fixtures/ (the Rust graph tests make and use the same NeRF): a cube NeRF of 60 views
of 128 px trained 600 steps, and an absolute dynamics model trained on 48 pushes collected
through the real nodes."""
import hashlib
import os
import shutil
import subprocess
from pathlib import Path

from conftest import ROOT, DomainLease, nerfpush_bin

FIXTURES = ROOT / 'target' / 'test-fixtures'


def _nerfpush(*args, domain=None, timeout=1800, rust_log=None):
    """`nerfpush ARGS`, which must succeed; its output, stdout then stderr. `rust_log` sets
    RUST_LOG (else the environment's, or warn)."""
    env = dict(os.environ)
    if domain is not None:
        env['ROS_DOMAIN_ID'] = str(domain)
    if rust_log:
        env['RUST_LOG'] = rust_log
    env.setdefault('RUST_LOG', 'warn')
    r = subprocess.run([nerfpush_bin(), *map(str, args)], env=env, capture_output=True, text=True, timeout=timeout)
    assert r.returncode == 0, f'nerfpush {" ".join(map(str, args))}: {r.stderr[-3000:]}'
    return r.stdout + r.stderr


def collect(object, pushes, nerf, out, rust_log=None):
    """`nerfpush collect` with 2 workers (trajectories of 10), on three domains leased for it; its
    output."""
    lease = DomainLease(3)
    try:
        return _nerfpush('collect', '--object', object, '--pushes', pushes, '--workers', 2, '--trajectory-length', 10, '--model', nerf,
                         '--out', out, '--domain-base', lease.id + 1, domain=lease.id, rust_log=rust_log)
    finally:
        lease.release()


def _stamp(object: str) -> str:
    """The object as `nerfpush assets` wrote it (its object.json: frame, extents, push height): a
    fixture made for another version of the object is made again."""
    return hashlib.sha256((ROOT / 'data' / 'objects' / object / 'object.json').read_bytes()).hexdigest()


def _fresh(d: Path, done: Path, object: str) -> bool:
    """Whether the fixture `done` in `d` exists and was made for the object as it is now. One
    without a stamp (the Rust tests make the cube's NeRF) is taken as made now and stamped."""
    stamp = d / 'object.sha256'
    if not (done / 'model.json').exists():
        return False
    if not stamp.exists():
        stamp.write_text(_stamp(object))
    return stamp.read_text() == _stamp(object)


def small_cube_nerf() -> Path:
    """The same fixture as nodes/nerfpush/tests/common/mod.rs's small_cube_nerf."""
    return small_nerf('cube')


def small_nerf(object: str) -> Path:
    """A NeRF of `object` of 60 views of 128 px trained 600 steps (the cube's is the Rust tests')."""
    d = FIXTURES / f'{object}-nerf'
    model = d / 'model'
    if not _fresh(d, model, object):
        shutil.rmtree(d, ignore_errors=True)
        _nerfpush('nerf', 'render', '--object', object, '--out', d / 'dataset', '--views', 60, '--size', 128)
        _nerfpush('nerf', 'train', '--data', d / 'dataset', '--out', d / 'model.partial', '--steps', 600, '--max-seconds', 900,
                  '--samples', 8192, '--log2-table-size', 14, '--max-resolution', 256)
        (d / 'model.partial').rename(model)
        (d / 'object.sha256').write_text(_stamp(object))
    return model


def small_cube_dynamics() -> Path:
    """An absolute model of the cube from 400 random pushes (2 workers, trajectories of 10), 300
    epochs: enough for MPPI to turn the cube as well as move it (48 pushes were, while the
    simulated cube could not turn). The directory's name changes with the recipe, so a cache of
    another one is not reused."""
    d = FIXTURES / 'cube-dynamics-400'
    model = d / 'absolute'
    if not _fresh(d, model, 'cube'):
        nerf = small_cube_nerf()
        shutil.rmtree(d, ignore_errors=True)
        d.mkdir(parents=True)
        collect('cube', 400, nerf, d / 'pushes')
        _nerfpush('dynamics', 'train', '--bag', d / 'pushes', '--model', 'absolute', '--epochs', 300, '--out', d / 'absolute.partial')
        (d / 'absolute.partial').rename(model)
        (d / 'object.sha256').write_text(_stamp('cube'))
    return model


def small_dynamics(object: str, pushes: int = 120, epochs: int = 150) -> Path:
    """An absolute model of `object` from `pushes` random pushes through the real nodes (2
    workers on domains of their own), for tests that need a model, not a good one."""
    d = FIXTURES / f'{object}-dynamics-{pushes}-{epochs}'
    model = d / 'absolute'
    if not _fresh(d, model, object):
        nerf = small_nerf(object)
        shutil.rmtree(d, ignore_errors=True)
        d.mkdir(parents=True)
        collect(object, pushes, nerf, d / 'pushes')
        _nerfpush('dynamics', 'train', '--bag', d / 'pushes', '--model', 'absolute', '--epochs', epochs, '--out', d / 'absolute.partial')
        (d / 'absolute.partial').rename(model)
        (d / 'object.sha256').write_text(_stamp(object))
    return model
