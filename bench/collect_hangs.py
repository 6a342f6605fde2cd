#!/usr/bin/env python3
"""Short collections side by side, over and over: does a node ever hang at start-up?

CI once failed with `nerfpush collect`'s `worker in domain 89 was not ready within 180 s`. This
runs `nerfpush collect --object cube --pushes 40 --workers 2` in several loops at once (each loop
on domains of its own, `RUST_LOG=info` as the failing test had it), and when a node of a worker
has not logged its ready line 8 s after its collection started, it saves the node's thread
stacks (`gdb -p PID -batch -ex "thread apply all bt"`, if gdb is installed) to the output folder.
It found the RustDDS deadlock of `vendor/rustdds/NERFPUSH_PATCH.md` change 10 (about 1 % of
collections before that change).

Run it inside a network namespace with only loopback, from the repository root, after `cargo
build --workspace --bins` and with the tests' small cube NeRF made (`tests/run` makes it):

    unshare -n sh -c 'ip link set lo up && python3 bench/collect_hangs.py --loops 3 --runs 30'

It prints one line per collection and a summary: collections, failures, hangs seen.
"""
import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
READY = {
    'panda_sim': 'panda_sim ready',
    'action_sampler': 'action_sampler ready',
    'surface_server': 'surface_server ready',
    'recorder': 'recording to',
}


def processes_in(domain):
    """{binary name: pid} of the processes whose ROS_DOMAIN_ID is `domain`."""
    found = {}
    for pid in filter(str.isdigit, os.listdir('/proc')):
        try:
            env = Path(f'/proc/{pid}/environ').read_bytes().split(b'\0')
            exe = Path(f'/proc/{pid}/cmdline').read_bytes().split(b'\0')[0].decode()
        except OSError:
            continue
        if f'ROS_DOMAIN_ID={domain}'.encode() in env:
            found[os.path.basename(exe)] = int(pid)
    return found


def loop(k, args, out, tally, lock):
    base = args.domain_base + 10 * k
    for i in range(args.runs):
        bags = out / f'bags_{k}'
        shutil.rmtree(bags, ignore_errors=True)
        log_path = out / f'loop{k}_run{i}.log'
        env = dict(os.environ, RUST_LOG='info', ROS_DOMAIN_ID=str(base))
        t0 = time.monotonic()
        with open(log_path, 'w') as log:
            p = subprocess.Popen([str(args.bin / 'nerfpush'), 'collect', '--object', 'cube', '--pushes', '40', '--workers', '2',
                                  '--trajectory-length', '10', '--model', str(args.model), '--out', str(bags),
                                  '--domain-base', str(base + 1)], stdout=log, stderr=subprocess.STDOUT, env=env, cwd=ROOT)
            hung, checked = [], False
            while p.poll() is None:
                time.sleep(1)
                # Once, at 8 s: a ready line, once logged, stays in the log.
                if checked or time.monotonic() - t0 < 8:
                    continue
                checked = True
                text = log_path.read_text(errors='replace')
                for worker in (0, 1):
                    for binary, ready in READY.items():
                        if not re.search(rf'\[{binary}_{worker}\][^\n]*{ready}', text):
                            pid = processes_in(base + 1 + worker).get(binary)
                            hung.append(f'{binary}_{worker}')
                            if pid and shutil.which('gdb'):
                                bt = subprocess.run(['gdb', '-p', str(pid), '-batch', '-ex', 'thread apply all bt'],
                                                    capture_output=True, text=True).stdout
                                (out / f'loop{k}_run{i}_{binary}_{worker}.stacks.txt').write_text(bt)
        rc = p.wait()
        with lock:
            tally['runs'] += 1
            tally['failed'] += rc != 0
            tally['hung'] += bool(hung)
            print(f'loop {k} run {i}: exit {rc} in {time.monotonic() - t0:.0f} s' + (f', not ready at 8 s: {", ".join(hung)}' if hung else ''), flush=True)
        if rc == 0 and not hung:
            log_path.unlink()


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--loops', type=int, default=3, help='collections running at once')
    ap.add_argument('--runs', type=int, default=30, help='collections per loop')
    ap.add_argument('--domain-base', type=int, default=61, help='loop k uses domains BASE+10k .. BASE+10k+2')
    ap.add_argument('--bin', type=Path, default=ROOT / 'target' / 'debug', help='where nerfpush and the node binaries are')
    ap.add_argument('--model', type=Path, default=ROOT / 'target' / 'test-fixtures' / 'cube-nerf' / 'model', help='the NeRF the surface server loads')
    ap.add_argument('--out', type=Path, help='logs and stacks of failed or hung runs (default: a new temporary folder)')
    args = ap.parse_args()
    if args.loops < 1 or args.runs < 1 or args.domain_base + 10 * (args.loops - 1) + 2 > 101:
        sys.exit('--loops and --runs must be at least 1, and the domains must stay within 0-101')
    if not (args.model / 'model.json').exists():
        sys.exit(f'no NeRF model in {args.model} (tests/run makes the tests\' small cube NeRF there)')
    out = args.out or Path(tempfile.mkdtemp(prefix='collect_hangs_'))
    out.mkdir(parents=True, exist_ok=True)
    tally, lock = {'runs': 0, 'failed': 0, 'hung': 0}, threading.Lock()
    threads = [threading.Thread(target=loop, args=(k, args, out, tally, lock)) for k in range(args.loops)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    print(f'{tally["runs"]} collections, {tally["failed"]} failed, {tally["hung"]} with a node not ready at 8 s; logs and stacks in {out}')
    sys.exit(1 if tally['failed'] or tally['hung'] else 0)


if __name__ == '__main__':
    main()
