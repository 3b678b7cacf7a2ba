"""The README and docs/ against the code, without solving anything.

* The README opens with the two commands (``make demo``, ``make test``) and CI's ``.ci/run`` runs the second.
* Every shell command in the README's code blocks names a real make target, console script (with its
  sub-commands and ``--options``, and a node's ``-p`` parameters), script or file; every Python block
  compiles and its imports resolve.
* Every figure the README (and docs/performance.md) states sits in a figure table: a table whose rows name
  the benchmark command and the label it prints (``| command | printed as |`` columns), or a table after
  ``<!-- figures: COMMAND -->`` whose column headers are labels the command prints. The labels are checked
  statically: a label must occur in a string the script passes to ``print`` (f-string fields count by their
  names), or in a string of a project module the script imports (e.g. ``LiftMeasures.summary``). Outside
  figure tables, no measured-looking figure (times with decimals, ms, MB, iterations, ratios, medians).
* The README's relative links resolve (files and headings), and so do the docs' links within a file; the
  remote protocol's result-code table is the code's ``ResultCode``.
* Product files carry no tracker numbers, numbered "rounds" or notes about the computer they were written on.
"""
from __future__ import annotations

import ast
import re
import shlex
from pathlib import Path

import pytest
import yaml

REPO = Path(__file__).resolve().parents[1]
README = REPO / 'README.md'
PACKAGE = REPO / 'ros2_ws' / 'src' / 'exo_motion_predictor'
CORE = PACKAGE / 'exo_motion_predictor'
MAX_README_LINES = 350

# A measured figure in prose: a time with decimals, ms/µs, memory, iteration counts, ratios, medians, percentiles.
FIGURE = re.compile(r'\d+\.\d+\s?s\b|\d+(?:\.\d+)?\s?(?:ms|µs|MB|GB|MiB|KiB)\b|\d[\d,]*\s+iterations\b'
                    r'|\d+(?:\.\d+)?\s?×|\bmedian\s+\d|\bp(?:50|95|99)\s+\d', re.IGNORECASE)
FIGURE_HEADER = re.compile(r'\((?:s|ms|µs|MB)\)|\biterations\b|\bsolve\b|\btime\b', re.IGNORECASE)
FIGURES_TAG = re.compile(r'<!--\s*figures:\s*(.+?)\s*-->')

# Words a user of the toolkit cannot look up: tracker numbers, numbered rounds, the writer's computer.
TRACKER = re.compile(
    r'\bissues? #?\d+|\bround \d+\b|\b(?:first|second|third|fourth|fifth|sixth|seventh|eighth|ninth|tenth) rounds?\b'
    r"|\bthe issue(?:'s)\b|develop(?:ment) machine|(?:test|loaded|quiet|2-core) machine|other (?:sessions|jobs)\b"
    r"|second engine(?:er)", re.IGNORECASE)
PRODUCT_SUFFIXES = {'.py', '.md', '.msg', '.srv', '.action', '.yaml', '.yml', '.csv', '.sh', '.cfg', '.txt', '.xml',
                    '.json5', '.toml', '.ini'}
PRODUCT_NAMES = {'Makefile', 'Dockerfile', 'run'}
SKIP_DIRS = {'.git', '.venv', '.venv-peers', 'build', 'install', 'log', '__pycache__', '.pytest_cache'}


# --- reading Markdown ---------------------------------------------------------------------------------------

def code_blocks(text: str) -> list[tuple[str, str]]:
    """(language, body) of every fenced block."""
    return re.findall(r'^```(\w*)\n(.*?)^```', text, re.MULTILINE | re.DOTALL)


def prose_and_tables(text: str) -> tuple[list[str], list[tuple[str, list[list[str]]]]]:
    """The lines outside code blocks and tables, and each table as (the comment line before it, rows of cells)."""
    prose, tables, lines, i, fenced = [], [], text.splitlines(), 0, False
    while i < len(lines):
        line = lines[i]
        if line.startswith('```'):
            fenced = not fenced
        elif not fenced and line.startswith('|'):
            before = next((lines[k] for k in range(i - 1, max(i - 3, -1), -1) if lines[k].strip()), '')
            rows = []
            while i < len(lines) and lines[i].startswith('|'):
                rows.append([c.strip() for c in lines[i].strip().strip('|').split('|')])
                i += 1
            tables.append((before, [r for r in rows if not all(re.fullmatch(r':?-+:?', c) for c in r)]))
            continue
        elif not fenced:
            prose.append(line)
        i += 1
    return prose, tables


def slug(heading: str) -> str:
    """GitHub's anchor of a heading."""
    text = re.sub(r'[`*_]', '', heading.strip().lower())
    return re.sub(r'[^\w\- ]', '', text).replace(' ', '-')


# --- what a script prints -------------------------------------------------------------------------------------

def _render(node: ast.AST) -> str:
    if isinstance(node, ast.Constant) and isinstance(node.value, str):
        return node.value
    if isinstance(node, ast.JoinedStr):
        return ''.join(_render(v) for v in node.values)
    if isinstance(node, ast.FormattedValue):
        return '{' + ast.unparse(node.value) + '}'
    if isinstance(node, ast.BinOp) and isinstance(node.op, ast.Add):
        return _render(node.left) + _render(node.right)
    if isinstance(node, ast.IfExp):
        return _render(node.body) + _render(node.orelse)
    return '{}'


def printed_vocabulary(script: Path) -> list[str]:
    """The texts the script prints (one per print call, fields as {expression}), the names of the printed
    fields, and the strings of the project modules it imports."""
    tree = ast.parse(script.read_text(encoding='utf-8'))
    vocabulary = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == 'print':
            vocabulary += [_render(a) for a in node.args]
            for field in ast.walk(node):
                if isinstance(field, ast.FormattedValue):
                    vocabulary += [n.attr for n in ast.walk(field.value) if isinstance(n, ast.Attribute)]
        if isinstance(node, ast.ImportFrom) and (node.module or '').startswith('exo_motion_predictor.'):
            package = CORE.joinpath(*node.module.split('.')[1:])
            # from a module its names; from a package its modules
            modules = ([package / f'{a.name}.py' for a in node.names] if package.is_dir()
                       else [package.with_suffix('.py')])
            for module in modules:
                for n in ast.walk(ast.parse(module.read_text(encoding='utf-8'))):
                    if isinstance(n, (ast.JoinedStr, ast.Constant)):
                        vocabulary.append(_render(n))
    return [v for v in vocabulary if v]


def prints_label(script: Path, label: str) -> bool:
    return any(label.lower() in v.lower() for v in printed_vocabulary(script))


def check_benchmark_command(command: str) -> list[str]:
    """Errors of a benchmark command `benchmarks/X.py [--option value …]` (with or without scripts/run.sh python)."""
    tokens = shlex.split(command)
    tokens = tokens[2:] if tokens[:2] == ['scripts/run.sh', 'python'] else tokens
    if not tokens or not re.fullmatch(r'benchmarks/\w+\.py', tokens[0]):
        return [f'{command!r}: not a benchmark script (benchmarks/NAME.py)']
    script = REPO / tokens[0]
    if not script.is_file():
        return [f'{command!r}: {tokens[0]} does not exist']
    return [f'{command!r}: {tokens[0]} has no option {t}' for t in _options(tokens[1:])
            if not _declares(script.read_text(encoding='utf-8'), t)]


def _options(tokens: list[str]) -> list[str]:
    return [t.split('=')[0] for t in tokens if t.startswith('--')]


def _declares(source: str, option: str) -> bool:
    return f'"{option}"' in source or f"'{option}'" in source


def figure_tables(text: str) -> tuple[list[str], list[tuple[str, str]]]:
    """(errors, [(command, label)] checked) of the figure tables of a Markdown text; untagged figures are errors."""
    errors, checked = [], []
    prose, tables = prose_and_tables(text)
    for line in prose:
        if not FIGURES_TAG.search(line) and FIGURE.search(line):
            errors.append(f'a figure outside a figure table: {line.strip()!r}')
    for before, rows in tables:
        header, body = rows[0], rows[1:]
        names = [h.lower() for h in header]
        tag = FIGURES_TAG.search(before)
        if 'command' in names and 'printed as' in names:
            c, p = names.index('command'), names.index('printed as')
            for row in body:
                command, label = row[c].strip('`'), row[p].strip('`')
                wrong = check_benchmark_command(command)
                if not wrong and not prints_label(REPO / shlex.split(command)[0], label):
                    wrong.append(f'{command} prints no {label!r}')
                errors += wrong
                checked.append((command, label))
        elif tag:
            command = tag.group(1)
            errors += check_benchmark_command(command)
            script = REPO / [t for t in shlex.split(command) if t.startswith('benchmarks/')][0]
            for h in header[1:]:
                label = re.sub(r'\s*\([^)]*\)$', '', h).strip('` ')
                if not prints_label(script, label):
                    errors.append(f'{command} prints no column label {label!r}')
                checked.append((command, label))
        elif any(FIGURE_HEADER.search(h) for h in header) or any(FIGURE.search(c) for r in body for c in r):
            errors.append(f'a table of figures without its command: {" | ".join(header)}')
    return errors, checked


# --- shell commands -----------------------------------------------------------------------------------------

def console_scripts() -> dict[str, Path]:
    """Console script name -> the source file of its entry module (setup.py's entry points)."""
    text = (PACKAGE / 'setup.py').read_text(encoding='utf-8')
    return {name: CORE.joinpath(*module.split('.')[1:]).with_suffix('.py')
            for name, module in re.findall(r"'([\w-]+) = ([\w.]+):main'", text)}


def make_targets() -> set[str]:
    return set(re.findall(r'^([\w-]+):', (REPO / 'Makefile').read_text(encoding='utf-8'), re.MULTILINE))


def node_parameters(node: str) -> set[str]:
    schema = yaml.safe_load((CORE / 'data' / f'{node}_parameters.yaml').read_text(encoding='utf-8'))[node]
    names = set()

    def walk(tree: dict, prefix: str) -> None:
        for key, value in tree.items():
            if isinstance(value, dict) and 'type' in value:
                names.add(prefix + key)
            elif isinstance(value, dict):
                walk(value, prefix + key + '.')
    walk(schema, '')
    return names


def check_shell_command(line: str) -> list[str]:
    """Errors of one command line of the README's shell blocks (one command; `&&` chains are split first)."""
    tokens = shlex.split(line, comments=True)
    while tokens and re.fullmatch(r'[A-Z_]+=\S*', tokens[0]):  # VAR=value prefixes
        tokens = tokens[1:]
    if not tokens:
        return []
    scripts = console_scripts()
    head, args = tokens[0], tokens[1:]
    if head == 'make':
        return [f'{line!r}: no make target {t}' for t in args if '=' not in t and t not in make_targets()]
    if head == 'scripts/run.sh':
        if args[:1] == ['python']:
            if not (REPO / args[1]).is_file():
                return [f'{line!r}: {args[1]} does not exist']
            return [f'{line!r}: {args[1]} has no option {o}' for o in _options(args[2:])
                    if not _declares((REPO / args[1]).read_text(encoding='utf-8'), o)]
        if args[:1] == ['pytest']:
            return [f'{line!r}: {a} does not exist' for a in args[1:] if not a.startswith('-')
                    and not (REPO / a.split('::')[0]).exists()]
        return check_shell_command(shlex.join(args))
    if head in scripts:
        return _check_console_script(line, head, args, scripts[head])
    if head == 'ros2' and args[:1] == ['launch']:
        launch = PACKAGE / 'launch' / args[2]
        if args[1] != 'exo_motion_predictor' or not launch.is_file():
            return [f'{line!r}: no launch file {args[1]} {args[2]}']
        return [f'{line!r}: {args[2]} declares no argument {a.split(":=")[0]}' for a in args[3:]
                if f"'{a.split(':=')[0]}'" not in launch.read_text(encoding='utf-8')]
    if head == 'docker':
        errors = [f'{line!r}: {args[i + 1]} does not exist' for i, a in enumerate(args[:-1])
                  if a == '-f' and not (REPO / args[i + 1]).is_file()]
        if 'run' in args:
            compose = yaml.safe_load((REPO / 'docker' / 'compose.yaml').read_text(encoding='utf-8'))
            if args[-1] not in compose['services']:
                errors.append(f'{line!r}: compose.yaml has no service {args[-1]}')
        return errors
    return [f'{line!r}: {head} is not a make target, console script, benchmark or known tool']


def _check_console_script(line: str, head: str, args: list[str], source_file: Path) -> list[str]:
    source = source_file.read_text(encoding='utf-8')
    if head in ('exo-predict', 'exo-remote'):  # their task options are the task field list's
        source += (CORE / 'lift' / 'task_fields.py').read_text(encoding='utf-8')
    errors = []
    if args and not args[0].startswith('-') and head in ('exo-predict', 'exo-remote'):
        if not _declares(source, args[0]):
            errors.append(f'{line!r}: {head} has no sub-command {args[0]}')
    if '--ros-args' in args:
        ros = args[args.index('--ros-args') + 1:]
        args = args[:args.index('--ros-args')]
        for i, a in enumerate(ros[:-1]):
            if a == '-p' and ros[i + 1].split(':=')[0] not in node_parameters(head):
                errors.append(f'{line!r}: {head} has no parameter {ros[i + 1].split(":=")[0]}')
            if a == '--params-file' and not (REPO / ros[i + 1]).is_file():
                errors.append(f'{line!r}: {ros[i + 1]} does not exist')
    for i, a in enumerate(args[:-1]):
        if a == '-p':  # exo-suite's -p NODE:NAME:=VALUE
            node, name = args[i + 1].split(':=')[0].split(':')
            if name not in node_parameters(node):
                errors.append(f'{line!r}: {node} has no parameter {name}')
    return errors + [f'{line!r}: {head} has no option {o}' for o in _options(args) if not _declares(source, o)]


# --- the tests ------------------------------------------------------------------------------------------------

def readme() -> str:
    return README.read_text(encoding='utf-8')


def test_the_readme_opens_with_the_two_commands_and_ci_runs_its_test_command():
    language, first = code_blocks(readme())[0]
    commands = [shlex.split(line, comments=True) for line in first.splitlines()]
    commands = [shlex.join(c) for c in commands if c]
    assert language == 'bash' and commands[:2] == ['make demo', 'make test'], commands
    ci = [line.strip() for line in (REPO / '.ci' / 'run').read_text(encoding='utf-8').splitlines()]
    assert commands[1] in ci, '.ci/run does not run the README\'s test command'


def test_the_readme_is_a_guide():
    assert len(readme().splitlines()) <= MAX_README_LINES


def test_the_readme_shell_commands_name_what_exists():
    lines = [part.strip() for language, body in code_blocks(readme()) if language in ('bash', 'sh')
             for line in body.splitlines() for part in line.split('&&')]
    assert len(lines) > 20
    errors = [e for line in lines for e in check_shell_command(line)]
    assert not errors, '\n'.join(errors)


@pytest.mark.parametrize('line, error', [
    ('make deploy', 'no make target deploy'),
    ('exo-predict lift --load 15 --speed 3', 'exo-predict has no option --speed'),
    ('exo-remote fly --connect tcp/h:7447', 'exo-remote has no sub-command fly'),
    ('scripts/run.sh exo-suite -p lift_planner:problem.n_time:=5', 'lift_planner has no parameter problem.n_time'),
    ('scripts/run.sh simulated_wearer --ros-args -p sped:=0.5', 'simulated_wearer has no parameter sped'),
    ('scripts/run.sh python benchmarks/bench_nothing.py', 'does not exist'),
    ('docker compose -f docker/compose.yaml run --rm nobody', 'compose.yaml has no service nobody'),
    ('ros2 launch exo_motion_predictor exo_suite.launch.py no_such_arg:=1', 'declares no argument no_such_arg'),
    ('rm -rf build', 'rm is not a make target'),
])
def test_the_command_check_finds_what_does_not_exist(line, error):
    assert any(error in e for e in check_shell_command(line)), check_shell_command(line)


def test_the_readme_python_blocks_compile_and_import():
    blocks = [body for language, body in code_blocks(readme()) if language == 'python']
    assert len(blocks) >= 3
    for body in blocks:
        tree = ast.parse(body)
        compile(tree, 'README.md', 'exec')
        imports = ast.Module([n for n in tree.body if isinstance(n, (ast.Import, ast.ImportFrom))], [])
        exec(compile(imports, 'README.md', 'exec'), {})


@pytest.mark.parametrize('path', ['README.md', 'docs/performance.md'])
def test_every_figure_is_tagged_with_the_benchmark_that_prints_it(path):
    errors, checked = figure_tables((REPO / path).read_text(encoding='utf-8'))
    assert not errors, '\n'.join(errors)
    assert len(checked) >= 5  # the figure tables were found


def test_the_figure_check_sees_untagged_and_unprinted_figures():
    text = ('The cold solve takes 1.31 s.\n\n'
            '| figure | value | command | printed as |\n| --- | --- | --- | --- |\n'
            '| cold | 1 | `benchmarks/bench_lift.py` | `cold solve: mean` |\n'
            '| warm | 1 | `benchmarks/bench_lift.py --warm` | `warm` |\n\n'
            '| task | solve (s) |\n| --- | --- |\n| a | 0.5 |\n\n'
            '<!-- figures: scripts/run.sh python benchmarks/bench_battery.py -->\n\n'
            '| task | iterations | wingspan |\n| --- | --- | --- |\n| a | 3 | 2 |\n')
    errors, _ = figure_tables(text)
    for expected in ('outside a figure table', "prints no 'cold solve: mean'", 'has no option --warm',
                     'without its command', "column label 'wingspan'"):
        assert any(expected in e for e in errors), (expected, errors)
    assert not any("'iterations'" in e for e in errors)


def link_errors(doc: Path, *, other_files: bool) -> list[str]:
    """Errors of the relative links of a Markdown file: a missing heading (``#anchor``), and with
    `other_files` a missing file or a missing heading in it."""
    errors = []
    for target in re.findall(r'\]\(([^)\s]+)\)', doc.read_text(encoding='utf-8')):
        path, _, anchor = target.partition('#')
        if re.match(r'\w+://', target) or (path and not other_files):
            continue
        file = (doc.parent / path) if path else doc
        if not file.is_file():
            errors.append(f'{doc.name}: {target}: no file {path}')
        elif anchor and anchor not in {slug(h) for h in re.findall(r'^#+ (.+)$', file.read_text(encoding='utf-8'),
                                                                        re.MULTILINE)}:
            errors.append(f'{doc.name}: {target}: no heading #{anchor} in {file.name}')
    return errors


def test_the_readme_links_resolve():
    assert not link_errors(README, other_files=True), '\n'.join(link_errors(README, other_files=True))


def test_the_link_check_sees_missing_files_and_headings(tmp_path):
    doc = tmp_path / 'guide.md'
    doc.write_text('# Guide\n\n## Set-up\n\n[a](#set-up) [b](#teardown) [c](other.md) [d](guide.md#nowhere)\n')
    assert link_errors(doc, other_files=True) == ['guide.md: #teardown: no heading #teardown in guide.md',
                                                  'guide.md: other.md: no file other.md',
                                                  'guide.md: guide.md#nowhere: no heading #nowhere in guide.md']


def test_the_docs_links_within_a_file_resolve():
    errors = [e for doc in sorted((REPO / 'docs').glob('*.md')) for e in link_errors(doc, other_files=False)]
    assert not errors, '\n'.join(errors)


def test_the_result_code_table_is_the_codes():
    from exo_motion_predictor.lift.result_codes import ResultCode

    _, tables = prose_and_tables((REPO / 'docs' / 'remote-protocol.md').read_text(encoding='utf-8'))
    table = next(rows for _, rows in tables if rows[0][:2] == ['code', 'ROS `error_code`'])
    documented = {row[0].strip('`'): row[1] for row in table[1:]}
    assert documented == {c.name: '' if c.ros is None else str(c.ros) for c in ResultCode}


def product_files() -> list[Path]:
    files = []
    for path in REPO.rglob('*'):
        rel = path.relative_to(REPO)
        if any(part in SKIP_DIRS or part.endswith('.egg-info') for part in rel.parts[:-1]):
            continue
        if path.is_file() and (path.suffix in PRODUCT_SUFFIXES or path.name in PRODUCT_NAMES):
            files.append(path)
    return files


def test_no_tracker_numbers_rounds_or_machine_notes_in_product_files():
    files = product_files()
    assert REPO / 'README.md' in files and CORE / 'lift' / 'solve.py' in files and REPO / 'docs' / 'design-log.md' in files
    hits = [f'{p.relative_to(REPO)}:{n}: {m.group(0)!r}' for p in files
            for n, line in enumerate(p.read_text(encoding='utf-8', errors='replace').splitlines(), 1)
            for m in TRACKER.finditer(line)]
    assert not hits, '\n'.join(hits)


@pytest.mark.parametrize('text', ['see iss' + 'ue 14', 'Iss' + 'ues 13', 'the nin' + 'th round', 'in ro' + 'und 3',
                                  'while oth' + 'er jobs ran', 'on the develop' + 'ment machine',
                                  "the iss" + "ue's contract"])
def test_the_tracker_check_sees_them(text):
    assert TRACKER.search(text)
