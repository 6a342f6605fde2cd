"""CI-sized models the graph tests run on, made with the CLI as a user makes them and cached in
target/test-fixtures/ (the Rust graph tests make and use the same NeRF): a cube NeRF of 60 views
of 128 px trained 600 steps, and an absolute dynamics model trained on 48 pushes collected
through the real nodes."""
import os
import shutil
import subprocess
from pathlib import Path

from conftest import ROOT, nerfpush_bin

FIXTURES = ROOT / 'target' / 'test-fixtures'


def _nerfpush(*args, domain=0, timeout=1800):
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
    env.setdefault('RUST_LOG', 'warn')
    r = subprocess.run([nerfpush_bin(), *map(str, args)], env=env, capture_output=True, text=True, timeout=timeout)
    assert r.returncode == 0, f'nerfpush {" ".join(map(str, args))}: {r.stderr[-3000:]}'
    return r.stdout


def small_cube_nerf() -> Path:
    """The same fixture as nodes/nerfpush/tests/common/mod.rs's small_cube_nerf."""
    d = FIXTURES / 'cube-nerf'
    model = d / 'model'
    if not (model / 'model.json').exists():
        shutil.rmtree(d, ignore_errors=True)
        _nerfpush('nerf', 'render', '--object', 'cube', '--out', d / 'dataset', '--views', 60, '--size', 128)
        _nerfpush('nerf', 'train', '--data', d / 'dataset', '--out', d / 'model.partial', '--steps', 600, '--max-seconds', 900,
                  '--samples', 8192, '--log2-table-size', 14, '--max-resolution', 256)
        (d / 'model.partial').rename(model)
    return model


def small_cube_dynamics(domain: int) -> Path:
    """An absolute model of the cube from 400 random pushes (2 workers, trajectories of 10), 300
    epochs: enough for MPPI to turn the cube as well as move it (48 pushes were, while the
    simulated cube could not turn). The directory's name changes with the recipe, so a cache of
    another one is not reused."""
    d = FIXTURES / 'cube-dynamics-400'
    model = d / 'absolute'
    if not (model / 'model.json').exists():
        nerf = small_cube_nerf()
        shutil.rmtree(d, ignore_errors=True)
        d.mkdir(parents=True)
        _nerfpush('collect', '--object', 'cube', '--pushes', 400, '--workers', 2, '--trajectory-length', 10, '--model', nerf,
                  '--out', d / 'pushes', '--domain-base', domain, domain=domain)
        _nerfpush('dynamics', 'train', '--bag', d / 'pushes', '--model', 'absolute', '--epochs', 300, '--out', d / 'absolute.partial')
        (d / 'absolute.partial').rename(model)
    return model
