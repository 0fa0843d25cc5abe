"""Every default declared once (issue 18): the source tree holds each default of the seed, the
maps, the memory, the rewards and the learner fields in its declaration only.

The declarations: the scenario (``hazard_sim.scenario``, rewards included), the run settings
(``hazard_sim.runs``: seed, seeds, maps, iterations, epoch, pairs), the learner fields
(``segway_agent.learners``), the memory (``segway_agent.policies.MEMORY``) and the nodes' own
(``hazard_sim.nodes.common.declarations``, ``segway_agent.nodes.declarations``). A tool
derives its options from them; where its default differs, the declaration says so and why
(``Setting.tools``). The checks read the source (ast), so a re-added literal fails here:

* an ``add_argument`` of a declared option (``--seed``, ``--maps``, ``--alpha``, ...) with a
  literal ``default=`` or its own ``type=`` (``int``, ``SEED``, ``int_range(...)``);
* a function parameter or dataclass field named like a declared setting with a literal default
  (``seed=0``, ``maps=range(10)``, ``iterations: int = 1000``, ``memory=0``);
* a call of ``LearnerConfig`` / ``EpsilonSchedule`` / ``TrainConfig`` / ``Scenario`` /
  ``Rewards`` restating a declared default as a literal (``LearnerConfig(alpha=0.2)``).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from hazard_sim import runs, scenario
from hazard_sim.nodes.common.declarations import STATION, WORLD
from segway_agent.learners import LEARNER_SETTINGS
from segway_agent.nodes.declarations import AGENT
from segway_agent.policies import MEMORY

SRC = Path(__file__).resolve().parents[1] / "ros2_ws" / "src"
# where the defaults are declared (each literal default once, there)
DECLARATIONS = {"hazard_sim/hazard_sim/scenario.py", "hazard_sim/hazard_sim/runs.py",
                "segway_agent/segway_agent/learners.py", "hazard_sim/hazard_sim/nodes/common/declarations.py",
                "segway_agent/segway_agent/nodes/declarations.py"}
# another engineer is changing these now (issue 18 hand-over): the transfer study's own config
# restates alpha / gamma and types --seed; drop them from here when that branch has landed
NOT_YET: set[str] = set()  # modules not yet held to it (none)

DECLARED = {**scenario.SETTINGS, **runs.RUN, **LEARNER_SETTINGS, "memory": MEMORY}
FLAGS = {s.flag: s for s in DECLARED.values()}
# parameter / field names that carry one of these defaults (the issue's: seed, maps, memory,
# the rewards, the learner fields; and the run settings); a Rewards field is its reward_<name>
NAMES = {*runs.RUN, "memory", *LEARNER_SETTINGS, *scenario.names("rewards")}
REWARD_FIELDS = {n.removeprefix("reward_") for n in scenario.names("rewards")}
CONFIGS = {"LearnerConfig": LEARNER_SETTINGS, "EpsilonSchedule": {
    n.removeprefix("eps_"): s for n, s in LEARNER_SETTINGS.items() if n.startswith("eps_")},
    "TrainConfig": runs.RUN, "Scenario": scenario.SETTINGS,
    "Rewards": {n.removeprefix("reward_"): scenario.SETTINGS[n] for n in scenario.names("rewards")}}


def _literal(node: ast.AST | None) -> bool:
    """A default typed as a literal: a number, bool or string, a list / tuple of them, or
    ``range(...)`` / ``list(range(...))`` / ``tuple(range(...))``."""
    if node is None:
        return False
    if isinstance(node, ast.Constant):
        return node.value is not None
    if isinstance(node, ast.UnaryOp):
        return _literal(node.operand)
    if isinstance(node, (ast.List, ast.Tuple)):
        return bool(node.elts) and all(_literal(e) for e in node.elts)
    if isinstance(node, ast.Call) and isinstance(node.func, ast.Name):
        if node.func.id == "range":
            return True
        if node.func.id in ("list", "tuple") and node.args:
            return _literal(node.args[0])
    return False


def _own_type(node: ast.AST | None) -> bool:
    if isinstance(node, ast.Name):
        return node.id in ("int", "float", "SEED")
    return isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and \
        node.func.id in ("int_range", "float_range")


def _value(node: ast.AST):
    try:
        return ast.literal_eval(node)
    except ValueError:
        return None


def violations(source: str, where: str, declaration: bool = False) -> list[str]:
    """What in ``source`` (a module's text) types a declared default again."""
    out = []
    for n in ast.walk(ast.parse(source)):
        if isinstance(n, ast.Call) and isinstance(n.func, ast.Attribute) and \
                n.func.attr == "add_argument" and n.args and isinstance(n.args[0], ast.Constant) \
                and n.args[0].value in FLAGS:
            kw = {k.arg: k.value for k in n.keywords}
            if _literal(kw.get("default")):
                out.append(f"{where}:{n.lineno}: {n.args[0].value} with a literal default "
                           f"(take it from the declaration: hazard_sim.runs.add_argument)")
            if _own_type(kw.get("type")):
                out.append(f"{where}:{n.lineno}: {n.args[0].value} with its own type and range")
        if declaration:
            continue
        if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)):
            a = n.args
            pos = a.posonlyargs + a.args
            pairs = list(zip(pos[len(pos) - len(a.defaults):], a.defaults)) + \
                list(zip(a.kwonlyargs, a.kw_defaults))
            for arg, d in pairs:
                # (a string is another thing of the same name: the env's pairs="benchmark" mode)
                if arg.arg in NAMES and _literal(d) and not (
                        isinstance(_value(d), str) and DECLARED[arg.arg].kind is not str):
                    out.append(f"{where}:{n.lineno}: parameter {arg.arg}={ast.unparse(d)}")
        if isinstance(n, ast.ClassDef):
            names = NAMES | (REWARD_FIELDS if n.name == "Rewards" else set())
            for b in n.body:
                if isinstance(b, ast.AnnAssign) and isinstance(b.target, ast.Name) and \
                        b.target.id in names and _literal(b.value):
                    out.append(f"{where}:{b.lineno}: field {b.target.id} = {ast.unparse(b.value)}")
        if isinstance(n, ast.Call) and isinstance(n.func, ast.Name) and n.func.id in CONFIGS:
            for k in n.keywords:
                s = CONFIGS[n.func.id].get(k.arg)
                if s is not None and _literal(k.value) and _value(k.value) == s.default:
                    out.append(f"{where}:{n.lineno}: {n.func.id}({k.arg}={ast.unparse(k.value)}) "
                               f"restates the declared default")
    return out


def _sources():
    for path in sorted(SRC.rglob("*.py")):
        rel = path.relative_to(SRC).as_posix()
        if "/test/" in rel or rel in NOT_YET or "/build/" in rel:
            continue
        yield rel, path.read_text()


def test_no_tool_or_config_types_a_declared_default_again():
    found = [v for rel, text in _sources() for v in violations(text, rel, rel in DECLARATIONS)]
    assert not found, "\n".join(found)


@pytest.mark.parametrize("snippet", [
    'ap.add_argument("--seed", type=int, default=0)',
    'ap.add_argument("--maps", type=int_range(0, 9), nargs="+", default=list(range(10)))',
    'ap.add_argument("--memory", default=0)',
    'ap.add_argument("--iterations", type=int, default=300)',
    'ap.add_argument("--alpha", type=float, default=0.2)',
    'ap.add_argument("--reward-progress", type=float, default=0.02)',
    'def evaluate(make, scenario, maps=range(10), pairs=100, seed=0): pass',
    'def reset(seed: int = 1): pass',
    '@dataclass\nclass C:\n    iterations: int = 1000',
    '@dataclass\nclass Rewards:\n    progress: float = 0.02',
    'DEFAULT = LearnerConfig(alpha=0.2, backoff="near")',
    'Scenario(reward_progress=0.02)',
])
def test_a_re_added_literal_default_is_found(snippet):
    """The checker itself: each of these, added to a tool, fails the test above."""
    assert violations(snippet, "tool.py"), snippet


def test_derived_defaults_and_other_values_pass():
    ok = ('runs.add_argument(ap, runs.SEED, "figure")\n'
          'ap.add_argument("--pairs", default=None)\n'
          'def evaluate(make, maps=MAPS.default, seed=SEED.default): pass\n'
          'LearnerConfig(alpha=0.5, backoff="near")\n')
    assert violations(ok, "tool.py") == [], violations(ok, "tool.py")


def test_each_name_has_one_declaration_and_tools_defaults_say_why():
    """The nodes' seed and memory are the run's and the policy's declarations (their own help),
    not new ones; every tool default that differs is declared with its reason."""
    nodes = {f"{node}.{s.name}": s for node, ss in (("world", WORLD), ("station", STATION),
                                                    ("agent", AGENT)) for s in ss}
    for key in ("world.seed", "agent.seed"):
        s = nodes[key]
        assert (s.default, s.low, s.high) == (runs.SEED.default, runs.SEED.low, runs.SEED.high)
    assert (nodes["agent.memory"].default, nodes["agent.memory"].high) == \
        (MEMORY.default, MEMORY.high)
    for s in (*DECLARED.values(), *nodes.values()):
        for tool, value, why in s.tools:
            assert why.strip() and value != s.default, (s.name, tool)
    assert runs.SEED.default_for("demo") == 1 and runs.SEED.default_for("train") == 0


def test_the_tools_take_the_declared_defaults():
    from hazard_sim.cli import build_parser as engine
    from segway_agent.cli import benchmark, demo, evaluate, flood_speed, premise, train, tune
    from segway_agent.learners import DEFAULT_LEARNER
    from segway_agent.training import TrainConfig

    def defaults(parser, argv=()):
        return vars(parser.parse_args(list(argv)))

    t = defaults(train.build_parser(), ["--out", "x"])
    assert (t["seed"], t["maps"], t["iterations"], t["epoch"]) == (
        runs.SEED.default, list(runs.MAPS.default), runs.ITERATIONS.default, runs.EPOCH.default)
    assert t["alpha"] == DEFAULT_LEARNER.alpha and t["eps_decay"] == DEFAULT_LEARNER.epsilon.decay
    assert t["memory"] == MEMORY.default
    cfg = TrainConfig()
    assert (cfg.seed, cfg.maps, cfg.iterations, cfg.epoch) == (
        runs.SEED.default, runs.MAPS.default, runs.ITERATIONS.default, runs.EPOCH.default)
    e = defaults(evaluate.build_parser(), ["--policy", "random"])
    assert (e["seed"], e["maps"], e["pairs"]) == (0, list(runs.MAPS.default), runs.PAIRS.default)
    assert defaults(tune.build_parser(), ["--out", "x"])["iterations"] == \
        runs.ITERATIONS.default_for("tune") == 300
    assert defaults(flood_speed.build_parser())["memory"] == MEMORY.default_for("flood_speed") == 0
    assert defaults(premise.build_parser())["seeds"] == [0, 1, 2]
    assert defaults(benchmark.build_parser())["seed"] == runs.SEED.default
    figure = engine().parse_args(["figure"])
    assert figure.seed == runs.SEED.default_for("figure") == 3
    world = {s.name: s for s in WORLD}
    d = demo.build_parser().parse_args([])
    assert (d.seed, d.pair_index, d.tick_rate) == (
        world["seed"].default_for("demo"), world["pair_index"].default,
        world["tick_rate"].default_for("demo"))
    with pytest.raises(SystemExit):  # the world node's range, not the demo's own
        demo.build_parser().parse_args(["--pair-index", "100"])
