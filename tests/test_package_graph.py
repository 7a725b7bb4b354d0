"""The packages form a layered graph: no import cycle, no reach into another's internals.

Read from the sources (ast), tests excluded: an edge A → B is a module of package A importing
package B. Internals are names or modules whose last part starts with an underscore; another
package may use everything else. The graph printed on failure is the one to fix.
"""

import ast
import subprocess

import pytest

from aslam_testing import ROOT

PACKAGES = sorted(p.parent.name for p in ROOT.glob('aslam_*/package.xml'))


def imports(package):
    """Yield (file, imported module, imported names) for every aslam import in a package."""
    for path in sorted((ROOT / package / package).rglob('*.py')):
        tree = ast.parse(path.read_text(), filename=str(path))
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                for alias in node.names:
                    yield path, alias.name, ()
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                yield path, node.module, tuple(a.name for a in node.names)


def graph():
    """Return {package: {imported package, ...}} over the aslam packages."""
    edges = {p: set() for p in PACKAGES}
    for package in PACKAGES:
        for _, module, _ in imports(package):
            top = module.split('.')[0]
            if top in edges and top != package:
                edges[package].add(top)
    return edges


def test_no_import_cycle_between_packages():
    edges = graph()
    state = {}

    def visit(node, stack):
        state[node] = 'open'
        for nxt in sorted(edges[node]):
            if state.get(nxt) == 'open':
                cycle = stack[stack.index(nxt):] + [nxt]
                pytest.fail('import cycle: ' + ' -> '.join(cycle) + f'\ngraph: {edges}')
            if nxt not in state:
                visit(nxt, stack + [nxt])
        state[node] = 'done'

    for package in PACKAGES:
        if package not in state:
            visit(package, [package])


def test_no_package_imports_another_packages_internals():
    bad = []
    for package in PACKAGES:
        for path, module, names in imports(package):
            top = module.split('.')[0]
            if top not in PACKAGES or top == package:
                continue
            parts = module.split('.')[1:] + list(names)
            private = [p for p in parts if p.startswith('_') and not p.startswith('__')]
            if private:
                bad.append(f'{path.relative_to(ROOT)}: {module} {names}')
    assert not bad, "imports of other packages' internals:\n" + '\n'.join(bad)


def test_tests_and_benches_do_not_edit_sys_path():
    files = subprocess.run(['git', 'ls-files', '--cached', '--others', '--exclude-standard',
                            '*.py'], cwd=ROOT, capture_output=True, text=True, check=True)
    edits = ('sys.path.' + 'insert', 'sys.path.' + 'append')
    offenders = [name for name in files.stdout.split()
                 if (ROOT / name).is_file()
                 and any(e in (ROOT / name).read_text() for e in edits)]
    assert not offenders, f'sys.path edited in {offenders}: use aslam_testing instead'
