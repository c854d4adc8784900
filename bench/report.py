"""The runner's printed tables, one renderer per section (results as stored in the JSON)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from bench.table import table


def _rtf_cell(entry: dict[str, Any]) -> object:
    """A real-time factor, or the case's status when it did not run to the end."""
    if entry.get('status') == 'failed':
        return 'failed'
    value = entry.get('rtf_best')
    return f'{value:.1f}' + (' (fell)' if entry.get('status') == 'fell' else '')


def _compiled_cell(entry: dict[str, Any]) -> object:
    """The compiled engine's real-time factor, or '-' where it does not apply."""
    if entry.get('status') == 'skipped' or not entry:
        return '-'
    return _rtf_cell(entry)


def sim_speed(result: dict[str, Any]) -> list[str]:
    """Section 1: real-time factors per controller, solve_ivp beside ours, accuracy."""
    rows = [(name, _rtf_cell(cases['perfect']), cases['perfect'].get('us_per_period'),
             _compiled_cell(cases.get('compiled', {})),
             cases.get('compiled', {}).get('us_per_period', '-'),
             _rtf_cell(cases['imperfect']), cases['imperfect'].get('us_per_period'),
             _compiled_cell(cases.get('imperfect_compiled', {})),
             cases.get('imperfect_compiled', {}).get('us_per_period', '-'))
            for name, cases in result['controllers'].items()]
    lines = ['real-time factor (simulated s / wall s, best of N), straightening, 1 kHz; '
             'python and compiled engines:',
             *table(('controller', 'perfect', 'us/period', 'compiled', 'us/period',
                     'imperfect', 'us/period', 'compiled', 'us/period'), rows)]
    cpu = [(name, *(cases.get(case, {}).get(key, '-')
                    for key in ('rtf_cpu_best', 'rtf_first_best')
                    for case in ('compiled', 'imperfect_compiled')))
           for name, cases in result['controllers'].items()]
    lines += ['', 'compiled engine on CPU time (simulated s / process CPU s, best of N; what the '
              'wall figures become on an idle core), and first runs (wall; the gain designs not '
              'memoised, as in one balancer-sim run; the table above: repeated runs):',
              *table(('controller', 'perfect cpu', 'imperfect cpu', 'perfect first',
                      'imperfect first'), cpu)]
    jit = result.get('jit', {})
    if jit.get('status') == 'ok':
        lines += ['', 'compiled engine, one-off costs in a fresh process (angular_momentum, '
                  f"{jit['cold']['duration_s']:g} s run; numba {jit['cold']['numba']}):",
                  *table(('numba cache', 'import numba s', 'first compiled run s',
                          'second compiled run s', 'python run s'),
                         [(label, jit[label]['import_numba_s'], jit[label]['first_compiled_s'],
                           jit[label]['second_compiled_s'], jit[label]['python_s'])
                          for label in ('cold', 'warm')])]
    elif jit:
        lines += ['', f"compiled engine one-off costs: {jit.get('status')}: "
                  f"{jit.get('reason', jit.get('error', ''))}"]
    versus = result['perfect_vs_solve_ivp']
    ref = versus['reference']
    lines += ['', f"{versus['scenario']}; accuracy against {ref['method']} "
              f"(its own error, vs half the substeps: {ref['self_error_deg']:.2g} deg):",
              *table(('integration', 'x real time', 'wall s', 'max |dq| deg'),
                     [(versus[k]['method'], versus[k].get('rtf_best'),
                       versus[k].get('wall_best_s'), versus[k].get('max_error_deg'))
                      for k in ('ours', 'solve_ivp')]),
              f"ours is {versus['speedup_vs_solve_ivp']:.1f}x faster than solve_ivp"]
    acc = result['imperfect_accuracy']
    lines += ['', 'all imperfections, servo substeps vs 10x finer (max |dq|, deg):',
              *table(('encoders', 'substeps', 'finer', 'max |dq| deg', 'fell'),
                     [(k, v['substeps'], v['finer_substeps'], v['max_difference_deg'],
                       v['fell']) for k, v in acc.items()])]
    return lines


def step_cost(result: dict[str, Any]) -> list[str]:
    """Section 2: microseconds per control step."""
    def cell(entry: dict[str, Any]) -> object:
        return entry['us_best'] if entry['status'] == 'ok' else 'failed'
    rows = [(name, cell(c['steady']), cell(c['new_setpoint']), cell(c['trajectory']))
            for name, c in result['controllers'].items()]
    return ['us per control step (best of N): torque only; new setpoint each step (gains); '
            'new trajectory sample each step:',
            *table(('controller', 'steady', 'new setpoint', 'trajectory'), rows)]


def scaling(result: dict[str, Any]) -> list[str]:
    """Section 3: cost per simulated second and peak memory against length."""
    rows = []
    for label in ('sim_perfect', 'sim_imperfect'):
        for run in result[label]['runs']:
            if run['status'] != 'ok':
                rows.append((label, '-', 'failed', '-', '-', '-', '-'))
                continue
            rows.append((label, run['duration_s'], run['sim_wall_s'],
                         1e3 * run['sim_wall_s_per_sim_s'], run['rss_before_mib'],
                         run['rss_after_sim_mib'], run['trace_mib']))
    lines = ['cost of a run against its length (each in its own process; peak RSS after the '
             'imports, and after the run):',
             *table(('run', 'sim s', 'wall s', 'ms per sim s', 'RSS imports MiB',
                     'peak RSS MiB', 'trace MiB'), rows)]
    bag_rows = [(run['duration_s'], run['write_wall_s'], 1e3 * run['write_wall_s_per_sim_s'],
                 run['read_wall_s'], 1e3 * run['read_wall_s_per_sim_s'], run['bag_mib'],
                 run['rss_after_read_mib']) for run in result['bag']['runs']
                if run['status'] == 'ok']
    lines += ['', 'bags (write_trace_bag / read_trace_bag):',
              *table(('sim s', 'write s', 'ms/sim s', 'read s', 'ms/sim s', 'bag MiB',
                      'peak RSS MiB'), bag_rows)]
    growth = [result['sim_perfect']['worst_growth'], result['sim_imperfect']['worst_growth'],
              result['bag']['worst_growth_write'], result['bag']['worst_growth_read']]
    lines.append('worst growth of cost per simulated second (1 = linear): sim perfect '
                 + ', '.join(f'{g:.2f}' if g is not None else '-' for g in growth[:1])
                 + ', imperfect ' + (f'{growth[1]:.2f}' if growth[1] is not None else '-')
                 + ', bag write ' + (f'{growth[2]:.2f}' if growth[2] is not None else '-')
                 + ', bag read ' + (f'{growth[3]:.2f}' if growth[3] is not None else '-'))
    return lines


def peer(result: dict[str, Any]) -> list[str]:
    """Section 4: Drake beside ours."""
    ours, drake = result['ours'], result['drake']
    lines = [result['task']]
    rows: list[tuple[object, ...]] = [('ours (RK4, 1 step/period)', ours['rtf_best'],
                                       ours['wall_best_s'], ours['max_error_deg'], '-', '-')]
    fast = result.get('ours_compiled')
    if fast is not None:
        rows.append(('ours, compiled engine', fast['rtf_best'], fast['wall_best_s'],
                     ours['max_error_deg'], fast['max_difference_vs_python_deg'],
                     fast['speed_vs_python']))
    if drake.get('status') != 'ok':
        return [*lines, *table(('side', 'x real time', 'wall s', 'max err deg', 'vs ours deg',
                                'speed vs ours'), rows), f"Drake: skipped: {drake['reason']}"]
    for name, entry in drake['integrators'].items():
        rows.append((f'Drake {drake["drake"]} ({name})', entry['rtf_best'], entry['wall_best_s'],
                     entry['max_error_deg'], entry['max_difference_vs_ours_deg'],
                     entry['speed_vs_ours']))
    checks = result['checks']
    if fast is not None:
        lines.append("('vs ours' and 'speed vs ours': against the Python engine)")
    ratio = [] if fast is None else [
        'compiled engine vs Drake: ' + ', '.join(
            f'{value:.1f}x faster than Drake ({name})' if value >= 1.0
            else f'{1.0 / value:.1f}x slower than Drake ({name})'
            for name, value in fast.get('speed_vs_drake', {}).items())]
    return [*lines, *table(('side', 'x real time', 'wall s', 'max err deg', 'vs ours deg',
                            'speed vs ours'), rows), *ratio,
            f"LQR gains differ by {checks['lqr_gain_max_difference']:.2g}; accelerations at "
            f"random states by {checks['dynamics_max_difference']:.2g} rad/s^2"]


def ros_lockstep(result: dict[str, Any]) -> list[str]:
    """The ROS-graph benchmark's own lines, or why it was skipped."""
    if result.get('status') != 'ok':
        return [f"skipped: {result.get('reason', '')}"]
    table_lines = result.get('table')
    if isinstance(table_lines, list):
        return [str(line) for line in table_lines]
    return [f'{key}: {value}' for key, value in result.items() if not isinstance(value, dict)]


def targets(result: dict[str, Any]) -> list[str]:
    """Section 5: every target, met or not."""
    rows = [(name, t.get('value'), t.get('threshold'), t.get('unit', ''), t['status'])
            for name, t in result.items()]
    return [*table(('target', 'measured', 'threshold', 'unit', 'verdict'), rows), '',
            *(f"{name}: {t['wants']}" for name, t in result.items())]


RENDERERS: dict[str, Callable[[dict[str, Any]], list[str]]] = {
    'sim_speed': sim_speed, 'step_cost': step_cost, 'scaling': scaling, 'peer': peer,
    'ros_lockstep': ros_lockstep, 'targets': targets,
}
"""Section name -> its printed lines."""
