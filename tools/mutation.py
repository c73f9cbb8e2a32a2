"""Mutation testing of the modules that carry the paper's equations (``make mutation``).

mutmut 2 (pinned in ``requirements-mutation.txt``, installed into its own venv by the
Makefile) changes one operator, number or name of a module at a time and runs the module's
fast unit tests; a mutant whose tests still pass survives. mutmut works on a copy of the
tracked (and new, not ignored) files in ``build/mutation/tree``, never on the work tree.

Each test run would spend ~5 s importing torch and pytest, far more than the tests take, so
the runner is a fork server: one process imports torch, numpy, scipy, hypothesis and pytest
(never piaug_nav) and forks a child per mutant, which imports the mutated module afresh from
the copy (no bytecode is written, so no stale ``.pyc`` can stand in for a mutant) and runs
``pytest -x`` on the module's tests. The result is what ``python -m pytest`` would give.

Usage::

    python tools/mutation.py run MODULE [MODULE ...]   # resumable: mutmut keeps its cache
    python tools/mutation.py report                    # docs/results/mutation.md + .json
    python tools/mutation.py dump MODULE               # build/mutation/MODULE.json now

MODULE is a key of ``MODULES`` (kbm, losses, mppi, critics, state, rotations).
"""

import argparse
import gc
import json
import os
import pathlib
import re
import shutil
import signal
import socket
import sqlite3
import subprocess
import sys
import time

ROOT = pathlib.Path(__file__).resolve().parent.parent
WORK = ROOT / 'build' / 'mutation'
MUTMUT = WORK / 'venv' / 'bin' / 'mutmut'
CLIENT_PY = WORK / 'venv' / 'bin' / 'python'  # starts in 0.1 s (-S: no site, stdlib only)
REPORT = ROOT / 'docs' / 'results' / 'mutation.md'

# module -> (file mutated, the fast unit tests that cover it)
MODULES = {
    'kbm': ('piaug_nav/core/dynamics/kbm.py', ['test/test_dynamics_kbm_scan.py',
                                               'test/test_dynamics_kbm.py']),
    'losses': ('piaug_nav/core/training/losses.py', ['test/test_training_losses.py']),
    'mppi': ('piaug_nav/core/control/mppi.py', ['test/test_control_mppi.py',
                                                'test/test_control_mppi_update.py']),
    'critics': ('piaug_nav/core/control/critics.py', ['test/test_control_critics.py',
                                                      'test/test_control_mppi.py']),
    'state': ('piaug_nav/core/dynamics/state.py', ['test/test_dynamics_state.py']),
    'rotations': ('piaug_nav/core/dynamics/rotations.py', ['test/test_dynamics_rotations.py']),
}
CHILD_TIMEOUT = 120.0  # s, a mutant that makes the tests loop is killed (mutmut: timeout)
CHILD_TIMEOUT_CODE = 124


def _tree(name):
    """Return the copy of the work tree for module ``name`` (it keeps mutmut's cache)."""
    return WORK / f'tree-{name}'


def _sync_tree(tree):
    """Copy the tracked and new (not ignored) files of the work tree into ``tree``."""
    files = subprocess.run(['git', 'ls-files', '-co', '--exclude-standard', '-z'], cwd=ROOT,
                           check=True, capture_output=True).stdout.decode().split('\0')
    for name in filter(None, files):
        src = ROOT / name
        if src.is_file() and not name.startswith(('models/', 'docs/')):
            dst = tree / name
            dst.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dst)
    for cache in tree.rglob('__pycache__'):
        shutil.rmtree(cache, ignore_errors=True)


def serve(sock_path, tree):
    """Import the heavy dependencies once, then fork one pytest run per request."""
    sys.dont_write_bytecode = True
    os.chdir(tree)
    sys.path.insert(0, str(tree))
    import hypothesis  # noqa: F401
    import numpy  # noqa: F401
    import pytest
    import rclpy  # noqa: F401  (the test harness imports it)
    import scipy  # noqa: F401
    import torch  # noqa: F401
    assert not any(m.startswith('piaug_nav') for m in sys.modules), 'piaug_nav preloaded'
    gc.freeze()  # the children's collections (pytest runs several) skip the preloaded heap
    server = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    server.bind(sock_path + '.tmp')
    server.listen(1)
    os.replace(sock_path + '.tmp', sock_path)  # appears only once it listens
    while True:
        conn, _ = server.accept()
        with conn:
            args = json.loads(conn.makefile().readline())
            pid = os.fork()
            if pid == 0:
                server.close()
                devnull = os.open(os.devnull, os.O_WRONLY)
                os.dup2(devnull, 1)
                os.dup2(devnull, 2)
                code = 3
                try:
                    code = int(pytest.main(args))
                finally:
                    os._exit(code)
            deadline = time.monotonic() + CHILD_TIMEOUT
            while True:
                done, status = os.waitpid(pid, os.WNOHANG)
                if done:
                    code = os.waitstatus_to_exitcode(status)
                    break
                if time.monotonic() > deadline:
                    os.kill(pid, signal.SIGKILL)
                    os.waitpid(pid, 0)
                    code = CHILD_TIMEOUT_CODE
                    break
                time.sleep(0.02)
            try:
                conn.sendall(b'%d\n' % code)
            except OSError:
                pass  # mutmut gave up on this run (its own timeout)


def client(sock_path, args):
    """Run pytest ``args`` in the fork server; exit 1 when the mutant is caught, else 0 or 3+.

    mutmut 2 counts only exit code 1 as killed. pytest exits 2 when a test module cannot be
    imported (a mutant that breaks the module at import) and the server 124 when the tests
    hang: both are the tests failing, so they become 1. Anything else (no reply, a usage
    error, no tests) stays as it is and shows up as a survivor to look at.
    """
    conn = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    conn.connect(sock_path)
    conn.sendall(json.dumps(args).encode() + b'\n')
    reply = conn.makefile().readline().strip()
    code = int(reply) if reply else 3
    sys.exit(1 if code in (1, 2, CHILD_TIMEOUT_CODE) else code)


def run(modules, log):
    """Run mutmut over ``modules`` one after another (resumable: mutmut's cache is kept)."""
    for name in modules:
        path, tests = MODULES[name]
        tree = _tree(name)
        _sync_tree(tree)
        sock = str(WORK / f'{name}.sock')
        env = _env(tree)
        if os.path.exists(sock):
            os.unlink(sock)
        server = subprocess.Popen([sys.executable, __file__, 'serve', sock, str(tree)], env=env)
        try:
            while not os.path.exists(sock):
                if server.poll() is not None:
                    raise SystemExit(f'mutation: the test server for {name} did not start')
                time.sleep(0.1)
            pytest_args = _pytest_args(tests)
            runner = ' '.join([str(CLIENT_PY), '-S', __file__, 'client', sock, '--']
                              + pytest_args)
            print(f'[mutation] {name}: {path} with {" ".join(tests)}', file=log, flush=True)
            start = time.time()
            # mutmut exits with a bit mask of its outcomes (survivors -> non-zero): not an error
            subprocess.run([str(MUTMUT), 'run', '--paths-to-mutate', path, '--tests-dir',
                            'test', '--runner', runner, '--no-progress', '--simple-output',
                            '--test-time-base', '60'], cwd=tree, env=env, stdout=log,
                           stderr=subprocess.STDOUT)
            _dump(name, path, tree)
            print(f'[mutation] {name}: done in {time.time() - start:.0f} s', file=log,
                  flush=True)
        finally:
            server.terminate()
            server.wait()


STATUSES = {'ok_killed': 'killed', 'bad_survived': 'survived', 'bad_timeout': 'timeout',
            'ok_suspicious': 'suspicious', 'untested': 'untested', 'skipped': 'skipped'}


def _env(tree):
    """Return the environment the mutants' tests run in (fork server and rechecks alike)."""
    # no plugin discovery (a second per run in this venv): hypothesis' plugin named in the args
    return dict(os.environ, PYTHONPATH=str(tree), PYTHONDONTWRITEBYTECODE='1',
                OMP_NUM_THREADS='1', MKL_NUM_THREADS='1', PYTEST_DISABLE_PLUGIN_AUTOLOAD='1')


def _pytest_args(tests):
    return ['-x', '-q', '-p', 'no:cacheprovider', '-p', '_hypothesis_pytestplugin',
            '--assert=plain'] + tests


def _tests_hash(tree):
    """Return mutmut's hash of the tree's tests (what a mutant's result was tested against)."""
    code = 'from mutmut.cache import hash_of_tests; print(hash_of_tests(["test"]))'
    return subprocess.run([str(CLIENT_PY), '-c', code], cwd=tree, check=True,
                          capture_output=True, text=True).stdout.strip()


def _recheck(name, path, tree, mutant):
    """Apply one mutant to the tree and run the module's tests; return its new status.

    'ok_killed' when they fail (or hang), 'bad_survived' when they pass, 'skipped' when the
    mutant no longer applies (its line is gone from the file).
    """
    source = tree / path
    original = source.read_bytes()
    try:
        # mutmut apply exits 1 after applying some mutants: what counts is that the file changed
        subprocess.run([str(MUTMUT), 'apply', str(mutant)], cwd=tree, capture_output=True)
        if source.read_bytes() == original:
            return 'skipped'
        try:
            result = subprocess.run([sys.executable, '-m', 'pytest']
                                    + _pytest_args(MODULES[name][1]), cwd=tree,
                                    env=_env(tree), capture_output=True,
                                    timeout=5 * CHILD_TIMEOUT)
        except subprocess.TimeoutExpired:
            return 'ok_killed'  # as mutmut: a mutant that makes the tests hang is detected
        return 'ok_killed' if result.returncode != 0 else 'bad_survived'
    finally:
        source.write_bytes(original)


def _dump(name, path, tree):
    """Write WORK/NAME.json: the counts and the diff of every survivor (mutmut's cache).

    Only the mutants of ``path`` count: the cache also keeps those of a file's earlier path
    (the modules moved under ``piaug_nav/core/`` in issue 13), which ``mutmut result-ids``
    would count with them. A survivor recorded against older tests is run again against the
    current ones (``_recheck``) and its row updated: mutmut re-tests survivors when the tests
    change, but misses rows whose line numbers it failed to follow after an edit of the file
    (seen 2026-12-17 for the three identical ``@torch.jit.export`` lines of kbm.py and for
    mppi.py's ``break``).
    """
    current = _tests_hash(tree)
    query = ('SELECT m.id, m.status, m.tested_against_hash FROM mutant m JOIN line l ON '
             'm.line = l.id JOIN sourcefile f ON l.sourcefile = f.id WHERE f.filename = ?')
    db = sqlite3.connect(tree / '.mutmut-cache')
    try:  # closed while mutmut apply reads it (a pending write would lock it)
        stale = [m for m, status, tested in db.execute(query, (path,)).fetchall()
                 if status == 'bad_survived' and tested != current]
    finally:
        db.close()
    results = [(_recheck(name, path, tree, m), current, m) for m in stale]
    with sqlite3.connect(tree / '.mutmut-cache') as db:
        db.executemany('UPDATE mutant SET status = ?, tested_against_hash = ? WHERE id = ?',
                       results)
        rows = [(m, status) for m, status, _ in db.execute(query, (path,)).fetchall()]
    db.close()
    out = {'module': name, 'path': path, 'counts': dict.fromkeys(STATUSES.values(), 0),
           'survived': [], 'rechecked': len(stale)}
    for mutant, status in sorted(rows):
        out['counts'][STATUSES[status]] += 1
        if status != 'bad_survived':
            continue
        diff = subprocess.run([str(MUTMUT), 'show', str(mutant)], cwd=tree,
                              capture_output=True, text=True).stdout
        lines = [ln for ln in diff.splitlines() if re.match(r'^[-+@]', ln)
                 and not ln.startswith(('---', '+++'))]
        out['survived'].append({'id': int(mutant), 'diff': lines})
    (WORK / f'{name}.json').write_text(json.dumps(out, indent=1))


# Surviving mutants judged equivalent (no test can tell them apart) or out of the equations'
# scope: (module, the mutated line as mutmut writes it, stripped) -> why.
_NORMALISED = ('equivalent: each candidate row is scaled by one positive factor, which the '
               'normalisation two lines below removes')
_NAN_HEADING = ('not equivalent in the critic, equivalent for the controller: a NaN heading '
                'with a finite position puts every footprint circle at the centre (0) or '
                "along +x (1); with the default turning-radius cost-to-go that sample's "
                'waypoint cost is NaN too (its final heading), which MPPI turns into inf, '
                'and a plan with it fails validation; no value is specified, so no test '
                'pins one')
_WIDER = ('equivalent in value: more samples are handed to the exact step loop (kbm_rollout), '
          "which gives the closed form's numbers where the closed form holds")
_EARLIER = ('equivalent in value: the exact step loop starts at an earlier step (or the same), '
            'and the loop is exact from any step')
_COPY = ('equivalent in value: whether the actions are copied to K-contiguous rows changes the '
         'speed of the scan, not its numbers')
# the footprint grid's fast path (filter the cells, then cost them) is right only where the
# cell -> cost map is monotone; the other path (cost, then filter) is right everywhere
_SLOW_PATH = ('equivalent in results: the fast path is taken for fewer configurations (one '
              'boundary value, or a stricter bound); the other path gives the same grid')
_NO_CRITIC = ('equivalent: CostConfig refuses a critic name without its section before MPPI '
              "is built, and its sections are the registry's names, so check_names never "
              'raises for a config that exists')
EXPLAINED = {
    ('rotations', 'q_abs = torch.sqrt(torch.clamp(four_sq, min=2e-12))  # 2|w|, 2|x|, 2|y|, '
     '2|z|'): 'equivalent: the floor only keeps the never-chosen candidates (the largest '
    '|component| is >= 1/2) finite; 1e-12 or 2e-12 gives the same result',
    ('rotations', '], dim=-2) * (2.0 * q_abs.unsqueeze(-1))'): _NORMALISED,
    ('rotations', '], dim=-2) / (3.0 * q_abs.unsqueeze(-1))'): _NORMALISED,
    ('rotations', '], dim=-2) / (2.0 / q_abs.unsqueeze(-1))'): _NORMALISED,
    ('rotations', 'best = torch.argmax(q_abs, dim=-1, keepdim=True).unsqueeze(-2).expand('
     'm.shape[:-2] + (1, 4))'): 'equivalent: the keepdim argmax ends in a dim of size 1, so '
    'unsqueeze(-1) and unsqueeze(-2) give the same (..., 1, 1) shape',
    ('rotations', 'wxyz = torch.where(wxyz[..., :1] <= 0, -wxyz, wxyz)'): 'equivalent: it only '
    'differs when w == 0 exactly (180 degree rotations), where q and -q are the same rotation '
    'and both satisfy the documented w >= 0',
    ('losses', 'return kbm_rollout(x0, actions, pitch.unsqueeze(+1), constants.to(state.dtype), '
     'kbm.dt,'): 'equivalent: the pitch of a (B, 16) state is (B,), for which unsqueeze(1) and '
    'unsqueeze(-1) are the same',
    ('losses', 'observed = torch.cat([net.image_encoder(image), net.maps_encoder(maps)], '
     'dim=+1)'): 'equivalent: the encoders return (B, F), for which dim 1 is dim -1',
    ('losses', 'contexts.append(net.fusion(torch.cat([observed, encoded], dim=+1)))'):
    'equivalent: both parts are (B, F), for which dim 1 is dim -1',
    **{('mppi', line): 'equivalent: the verdicts are compared by identity and their values '
       'are never read; this value is still distinct from the others (one equal to another '
       "member's would make an alias, which test_validation_verdicts_are_four_distinct_members "
       'catches)' for line in ('OK = None', 'NON_FINITE = None', 'OUT_OF_BOUNDS = None',
                               'LETHAL = 4', 'LETHAL = None')},
    **{('mppi', line): 'equivalent: command always passes both fields (None when no sample is '
       'kept), so the defaults are never used' for line in (
        'samples: Optional[Tensor] = ""  # (n, T, 16) lowest-cost sampled rollouts, if kept',
        'sample_costs: Optional[Tensor] = ""  # (n,) their costs, ascending')},
    ('mppi', 'samples = ""  # (states, costs) of the lowest-cost rollouts, for visualisation'):
    'equivalent: command unpacks it into the two fields, and "" unpacks into none, which '
    'leaves them None',
    ('mppi', 'self.device = None'): 'equivalent on the CPU: device None is the default device; '
    'the CUDA path is not exercised on this machine (no GPU)',
    **{('mppi', f"with record_function('XXmppi.{label}XX'):{tail}"): 'equivalent in results: a '
       'profiler label, read only by `piaug bench mppi --stages`' for label, tail in (
        ('encode', '  # stage labels: piaug bench mppi --stages'), ('sample', ''),
        ('rollout', ''), ('update', ''))},
    ('mppi', "with record_function('XXmppi.plan_and_validateXX'):"): 'equivalent in results: a '
    'profiler label, read only by `piaug bench mppi --stages`',
    ('mppi', 'encode_ms, 1001.0 * (time.perf_counter() - t0),'): 'not killed: a unit factor off '
    'by 0.1 % in solve_ms, which no test bounds that closely',
    ('mppi', 'encode_ms = 1001.0 * (time.perf_counter() - t0)'): 'not killed: a unit factor '
    'off by 0.1 %; the test bounds encode_ms by the solve and the call, which 0.1 % of a '
    'few milliseconds stays inside',
    **{('mppi', line): 'equivalent unless an action lies exactly 1e-6 outside a bound '
       '(float32 equality at the tolerance)' for line in (
        'if ((actions <= self.low - 1e-6) | (actions > self.high + 1e-6)).any():',
        'if ((actions < self.low - 1e-6) | (actions >= self.high + 1e-6)).any():')},
    ('mppi', 'self.low = torch.tensor([cfg.throttle_limits[1], cfg.steer_limits[0]], '
     'device=self.device)'): 'equivalent: reset(), the last call of __init__, sets low[0] to '
    'throttle_limits[0] (no stall floor) before anything reads it',
    ('mppi', 'return torch.softmax(-(costs + costs.min()) / temperature, dim=0)'):
    'equivalent: softmax is invariant to adding a constant, and torch.softmax subtracts the '
    'maximum itself, so no overflow either',
    ('mppi', '-@torch.jit.script'): 'equivalent in results: TorchScript compilation of '
    '_rate_limit changes its speed, not its values',
    ('state', 'cp, sp = torch.cos(+pitch), torch.sin(-pitch)'): 'equivalent: cos is even',
    ('state', 'shape = torch.broadcast_tensors(kbm[..., 1], pitch, roll, z)[0].shape'):
    'equivalent: every component of kbm has the same shape',
    ('state', 'shape = torch.broadcast_tensors(kbm[..., 0], pitch, roll, z)[1].shape'):
    'equivalent: all outputs of broadcast_tensors have the same shape',
    ('kbm', 'batch = torch.broadcast_tensors(state[..., 1], accel[0])[0].shape'):
    'equivalent: every component of the state has the same shape',
    ('kbm', 'batch = torch.broadcast_tensors(state[..., 0], accel[0])[1].shape'):
    'equivalent: all outputs of broadcast_tensors have the same shape',
    ('kbm', 'kt, kb, kf, kg, ks, gain = c[1], c[2], c[3], c[4], c[6], c[6]'): 'equivalent in '
    'value: with Ks = steer_gain < 0, kappa < 0 and kbm_scan takes its exact fallback '
    '(kbm_rollout), so only the speed changes (no test checks which path is taken)',
    ('kbm', 'if kappa <= 0.0:  # not a convex step: the clamp after each step does not '
     'commute with it'): 'equivalent in value: kappa = 0 (h = 0 or 2) then takes the exact '
    'loop (kbm_rollout) instead of the closed form; only the speed changes',
    ('kbm', '-@torch.jit.export'): "equivalent (the model file's rollout, mutant of line 319): "
    'forward calls rollout, so TorchScript compiles it and keeps it callable without the '
    'decorator; the same removal on encode (not called by forward) is killed',
    ('kbm', 'ref = kbm_rollout(state, u.permute(2, 1, 0), pitch.unsqueeze(+1),'):
    'equivalent: pitch is (B,), for which unsqueeze(1) and unsqueeze(-1) are the same',
    ('kbm', 'x0, y0, psi0, v0, d0 = state.unbind(+1)'):
    'equivalent: the KBM state is (B, 5), for which dim 1 is dim -1',
    ('kbm', 'return network_to_kbm(state)[1].unsqueeze(+1)'): 'equivalent: the pitch of a '
    '(B, 16) state is (B,), for which unsqueeze(1) and unsqueeze(-1) are the same',
    **{('kbm', line): _WIDER for line in (
        'rows = ((torch.minimum(vs.amin(0), vm.amin(0)) <= 1.0) | (v[1:].amax(0) > max_speed)',
        'rows = ((torch.minimum(vs.amin(0), vm.amin(0)) <= 0.0) | (v[1:].amax(0) >= max_speed)',
        '| (v[1:].amin(0) <= min_speed))')},
    **{('kbm', line): _EARLIER for line in (
        'bad = (vs <= 1.0) | (vm <= 0.0) | (v[1:] > max_speed) | (v[1:] < min_speed)',
        'bad = (vs <= 0.0) | (vm <= 1.0) | (v[1:] > max_speed) | (v[1:] < min_speed)',
        'bad = (vs <= 0.0) | (vm <= 0.0) | (v[1:] >= max_speed) | (v[1:] < min_speed)',
        'bad = (vs <= 0.0) | (vm <= 0.0) | (v[1:] > max_speed) | (v[1:] <= min_speed)')},
    ('kbm', 'bad = (vs <= 0.0) | (vm < 0.0) | (v[1:] > max_speed) | (v[1:] < min_speed)'):
    'equivalent unless a midpoint speed is exactly 0.0 at the first step that leaves the '
    'regime, where sign(0) = 0 and the closed form differ by half a step of friction; no test '
    'hits that float exactly',
    **{('kbm', f"if u.stride(2) {op}:  # the scan reads K-rows; MPPI's samples already have "
        'them'): _COPY for op in ('== 1', '!= 2')},
    ('kbm', 'out[10:13] = 0.0'): 'equivalent: row 12 is written by the next line',
    ('kbm', 'torch.mul(v * tan_delta, row2 * (1.0 / wheelbase), out=out[12:16])'):
    'equivalent: torch resizes the 4-row view to the 3 rows of the product (with a warning), '
    'rows 12-14 as before',
    ('critics', 'inv = torch.rsqrt(torch.addcmul(c * c, s, s).clamp_min(2e-18))'):
    'equivalent: the floor only keeps a zero heading vector finite; (r00, r10) of a state has '
    'squared length cos^2(pitch) >= 0.03 for any pitch the vehicle drives, far above 1e-18',
    ('critics', 'i = torch.arange(t_len + 2, device=d.device)[:, None]'): 'equivalent: one more '
    'row of prefix sums (the total again), never gathered: the indices are <= T',
    ('critics', 'blocked = (start - steps).clamp_(0.0, 2.0).add_(torch.sign(d - radius[m]))'
     '.add_(1.0)'): 'equivalent: a step before the start is blocked (key >= T) whether the '
    'clamp gives 1 or 2; only blocked == 0 counts',
    ('critics', 'continue'): 'equivalent: once no sample reached waypoint m every start is T, '
    'so the later waypoints add nothing to the running sum or the count; only time is lost',
    ('critics', 'legs = torch.cat([(wps[1:] - wps[:-1]).norm(dim=+1), wps.new_zeros(1)])'):
    'equivalent: the differences are (M - 1, 2), so dim 1 is dim -1',
    ('critics', 'legs = torch.cat([(wps[1:] - wps[:-1]).norm(dim=-1), wps.new_zeros(2)])'):
    'equivalent: a second zero leg after the last waypoint changes no remaining length '
    'that is read (j < M)',
    ('critics', 'if cfg.turning_radius >= 0:'): 'equivalent: a Dubins path of radius 0 is the '
    'straight distance from the last step, which the else branch computes',
    ('critics', 'touch = torch.atan2(oy, ahead) - torch.acos((radius / centre).clamp(max=2.0))'):
    'equivalent: a ratio over 1 is a goal inside that turning circle, whose length the '
    'torch.where below replaces by inf whatever acos gives (NaN)',
    ('critics', 'if r >= 0:  # separable: the max of 2 r + 1 shifted copies along each axis'):
    'equivalent: with r = 0 the filter is one copy, the identity; only time is spent',
    ('critics', 'DEAD_AHEAD = 2e-05'): 'equivalent: any snap between float32 rounding (~1e-7 '
    'rad) and the smallest real turn a sample makes works alike; the tests check both ends',
    ('critics', 'turn = torch.where((turn <= 0) & (turn > -DEAD_AHEAD), torch.zeros_like(turn), '
     'turn)'): 'equivalent: a turn of exactly 0 is set to 0',
    ('critics', 'turn = torch.where((turn < 0) & (turn >= -DEAD_AHEAD), torch.zeros_like(turn), '
     'turn)'): 'equivalent: only a turn of exactly -DEAD_AHEAD differs',
    ('critics', 'if len(_FOOTPRINT_CACHE) >= 8:'): 'equivalent in results: the bound on the '
    "cache's size (memory) moves by one entry",
    ('critics', 'if len(_FOOTPRINT_CACHE) > 9:'): 'equivalent in results: the bound on the '
    "cache's size (memory) moves by one entry",
    ('critics', "with torch.profiler.record_function(f'XXmppi.critic.{name}XX'):"):
    'equivalent in results: a profiler label, read only by `piaug bench mppi --stages`',
    ('critics', 'c, s = c.nan_to_num_(1.0), s.nan_to_num_(0.0)'): _NAN_HEADING,
    ('critics', 'c, s = c.nan_to_num_(0.0), s.nan_to_num_(1.0)'): _NAN_HEADING,
    ('critics', 'if r >= 0:  # separable: a 1-D max along each axis, the grid padded once with '
     '-inf'): 'equivalent: with r = 0 the padding is none and _running_max returns its input '
    '(width 1: no doubling step, the max of two equal slices)',
    ('critics', 'while 2 * w < width:'): 'equivalent: the width 2 r + 1 is odd, the doubled w '
    'even, so 2 w == width never holds',
    ('critics', 'e = torch.hypot(ex, ey).clamp_min(2e-09)'): "equivalent: e is the goal's "
    'distance from the right centre, > r (metres) wherever the CC length is used (inside the '
    'left circle), so the floor against e = 0 changes only entries torch.where replaces',
    ('critics', 'alpha = (0.5 * math.pi - torch.atan2(ey, ex) + torch.acos(cos_h.clamp(-2.0, '
     '1.0)))'): 'equivalent: cos_h = (3 r^2 + e^2) / (4 r e) > 0, so the lower bound never binds',
    ('critics', 'alpha = (0.5 * math.pi - torch.atan2(ey, ex) + torch.acos(cos_h.clamp(-1.0, '
     '2.0)))'): 'equivalent: inside the left circle r < e < 3 r (triangle inequality), where '
    'cos_h < 1; elsewhere the NaN of acos(> 1) is replaced by inf (torch.where)',
    ('critics', 'if cost and cfg.unknown_cost < 0.0 and cfg.lethal_penalty >= '
     'cfg.lethal_threshold / 100:'): _SLOW_PATH,
    ('critics', 'if cost and cfg.unknown_cost <= 0.0 and cfg.lethal_penalty > '
     'cfg.lethal_threshold / 100:'): _SLOW_PATH,
    ('critics', 'if cost and cfg.unknown_cost <= 0.0 and cfg.lethal_penalty >= '
     'cfg.lethal_threshold * 100:'): _SLOW_PATH,
    ('critics', 'unknown = None'): _NO_CRITIC,
    ('critics', "raise ValueError(f'XXunknown critic(s) {unknown}; known: {sorted(CRITICS)}XX')"):
    _NO_CRITIC,
}


def _score(counts):
    """Return (killed incl. timeouts, mutants tested) of a module's counts."""
    killed = counts['killed'] + counts['timeout']
    return killed, killed + counts['survived'] + counts['suspicious']


def report(out=REPORT, note=''):
    """Write docs/results/mutation.md (and .json) from build/mutation/<module>.json."""
    results = {}
    for name in MODULES:
        path = WORK / f'{name}.json'
        if path.exists():
            results[name] = json.loads(path.read_text())
    lines = ['# Mutation score of the equation modules', '',
             'Command (repository root; mutmut 2.5.1 in its own venv, '
             '`requirements-mutation.txt`):',
             '', '```bash', 'make mutation                      # all modules, one after another',
             'make mutation MUTATION_MODULES=kbm # one module', '```', '',
             'Each module is mutated against the fast unit tests that cover it '
             '(`tools/mutation.py` `MODULES`). Killed counts the mutants whose tests failed '
             '(timeouts included: a mutant that makes the tests hang is detected); the score '
             'is killed / tested. Untested mutants are those the run had not reached.', '',
             '| module | file | tests | mutants | killed | timeout | survived | untested | '
             'score | explained survivors | score without them |',
             '|---|---|---|---|---|---|---|---|---|---|---|']
    for name, r in results.items():
        c = r['counts']
        killed, tested = _score(c)
        explained = sum(1 for m in r['survived'] if _explanation(name, m))
        total = sum(c[k] for k in ('killed', 'timeout', 'survived', 'suspicious', 'untested'))
        score = f'{100.0 * killed / tested:.1f} %' if tested else '-'
        rest = tested - explained
        without = f'{100.0 * killed / rest:.1f} %' if rest else '-'
        tests = ', '.join(f'`{t}`' for t in MODULES[name][1])
        lines.append(f'| {name} | `{r["path"]}` | {tests} | {total} | {c["killed"]} | '
                     f'{c["timeout"]} | {c["survived"]} | {c["untested"]} | {score} | '
                     f'{explained} | {without} |')
    missing = [name for name in MODULES if name not in results]
    if missing:
        lines += ['', f'Not run yet: {", ".join(missing)}.']
    partial = [name for name, r in results.items() if r['counts']['untested']]
    if partial:
        lines += ['', f'Not finished (mutants left untested, the score is of those tested): '
                  f'{", ".join(partial)}.']
    if note:
        lines += ['', note]
    for name, r in results.items():
        if not r['survived']:
            continue
        lines += ['', f'## Surviving mutants of {name} (`{r["path"]}`)', '']
        for m in r['survived']:
            why = _explanation(name, m)
            lines += [f'Mutant {m["id"]}' + (f': {why}' if why else ': not explained yet'),
                      '', '```diff', *m['diff'], '```', '']
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_suffix('.md.tmp')
    tmp.write_text('\n'.join(lines).rstrip() + '\n')
    os.replace(tmp, out)
    tmp = out.with_suffix('.json.tmp')
    tmp.write_text(json.dumps(results, indent=1) + '\n')
    os.replace(tmp, out.with_suffix('.json'))


def _explanation(module, mutant):
    # keyed by the added line; a mutant that only removes a line, by '-' and the removed one
    added = [ln[1:].strip() for ln in mutant['diff'] if ln.startswith('+')]
    if not added:
        added = ['-' + ln[1:].strip() for ln in mutant['diff'] if ln.startswith('-')]
    return next((EXPLAINED[(module, a)] for a in added if (module, a) in EXPLAINED), '')


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    sub = parser.add_subparsers(dest='cmd', required=True)
    p = sub.add_parser('run')
    p.add_argument('modules', nargs='*', default=list(MODULES))
    p = sub.add_parser('report')
    p.add_argument('--note', default='', help='a paragraph added after the table')
    p = sub.add_parser('dump')
    p.add_argument('modules', nargs='+', choices=list(MODULES))
    p = sub.add_parser('serve')
    p.add_argument('sock')
    p.add_argument('tree')
    p = sub.add_parser('client')
    p.add_argument('sock')
    p.add_argument('pytest_args', nargs=argparse.REMAINDER)
    args = parser.parse_args(argv)
    if args.cmd == 'serve':
        serve(args.sock, args.tree)
    elif args.cmd == 'client':
        client(args.sock, [a for a in args.pytest_args if a != '--'])
    elif args.cmd == 'report':
        report(note=args.note)
    elif args.cmd == 'dump':
        for name in args.modules:
            _dump(name, MODULES[name][0], _tree(name))
    else:
        unknown = set(args.modules) - set(MODULES)
        if unknown:
            parser.error(f'unknown module(s): {", ".join(sorted(unknown))}')
        run(args.modules, sys.stdout)


if __name__ == '__main__':
    main()
