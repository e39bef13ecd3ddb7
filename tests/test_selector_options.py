"""Each selector declares its options (``SelectorOption``), and the declarations are true.

The command line (``netfeat select``'s flags and ``--selector-option``), its ``--help`` and the case
study read the declarations instead of the constructors, so a declaration that disagreed with its
constructor would mislead all three: every registered selector is checked against its constructor
(names, defaults, the bounds and choices it refuses).
"""

from __future__ import annotations

import inspect
import json
import re

import pytest

import netfeat as nf
from netfeat.cli import main
from netfeat.errors import ConfigError, InputError
from netfeat.selection import SELECTORS, SelectorOption, declared_options, selector_options, selectors_taking
from netfeat.validation import name_value_options, option_pairs


@pytest.fixture(scope="module")
def problem_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("options") / "scene.npz"
    nf.save_problem(path, nf.random_problem(robots=3, horizon=4, landmarks=60, rng=0))
    return str(path)


def _one_line_error(capsys, argv, match):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and match in err, err


@pytest.mark.parametrize("method", list(SELECTORS))
def test_the_declaration_is_the_constructor(method):
    cls = SELECTORS[method]
    declared = declared_options(cls)
    assert declared, f"{method} declares no options"
    params = {p.name: p for p in inspect.signature(cls).parameters.values()}
    assert [o.name for o in declared] == list(params)  # the same names, in the constructor's order
    for o in declared:
        assert params[o.name].default == o.default, (method, o.name)
        assert o.doc and o.doc[-1] != "."  # one line, listed after the name
    assert selector_options(cls) == {o.name for o in declared}


def _refused_values(o: SelectorOption) -> list:
    """Values just outside the declared kind, bounds and choices."""
    bad: list = ["not-a-value"] if o.kind != "choice" else ["not-a-choice", 3]
    if o.kind == "int":
        bad += [1.5] + ([int(o.low) - 1] if o.low is not None else []) + ([int(o.high) + 1] if o.high is not None else [])
    if o.kind == "float":
        bad += [float("nan")]
        if o.low is not None:
            bad.append(o.low if o.low_open else o.low - 1e-9)
        if o.high is not None:
            bad.append(o.high if o.high_open else o.high + 1e-9)
    if not o.none:
        bad.append(None)
    return [] if o.kind == "bool" else bad  # a bool option takes any truth value (bool(x))


@pytest.mark.parametrize("method", list(SELECTORS))
def test_the_constructor_refuses_what_the_declaration_refuses(method):
    cls = SELECTORS[method]
    cls()  # every default builds
    for o in declared_options(cls):
        for good in ([o.default] + list(o.choices) + ([o.low + (1 if o.kind == "int" else 0.5)] if o.low is not None
                                                        and o.high is None else [])):
            cls(**{o.name: good})
            assert o.check(good) == good
        for bad in _refused_values(o):
            with pytest.raises(InputError, match=o.name):
                cls(**{o.name: bad})
            with pytest.raises(InputError, match=o.name):
                o.check(bad)


def test_an_option_of_several_selectors_has_one_kind():
    kinds: dict[str, set] = {}
    for cls in SELECTORS.values():
        for o in declared_options(cls):
            kinds.setdefault(o.name, set()).add((o.kind, o.none))
    assert all(len(k) == 1 for k in kinds.values()), kinds
    assert selectors_taking("measure") == ["greedy", "lazy-greedy", "stochastic-greedy"]
    assert selectors_taking("no-such-option") == []


def test_a_kind_outside_the_four_is_refused():
    with pytest.raises(ValueError, match="kind"):
        SelectorOption("x", "text", "", "a string")
    o = SelectorOption("flag", "bool", False, "a switch")
    assert o.check(True) is True and o.flag == "--flag"
    with pytest.raises(InputError, match="'flag' parameter must be true or false"):
        o.check(1)
    assert SelectorOption("sketch_size", "int", None, "probes", low=1, none=True).flag == "--sketch-size"


def test_help_lists_every_selectors_options(capsys):
    with pytest.raises(SystemExit):
        main(["select", "--help"])
    out = capsys.readouterr().out
    listing = out.split("selectors and their options", 1)[1]
    for method, cls in SELECTORS.items():
        block = listing.split(f"\n  {method}: ", 1)[1].split("\n  ", 1)[1]  # its option lines follow its name
        for o in declared_options(cls):
            assert f"    {o.name} (" in block and o.doc in " ".join(listing.split()), (method, o.name)
            assert o.flag in out  # its own flag
    assert "--selector-option NAME=VALUE" in out


def _select(capsys, *argv):
    assert main(["select", *map(str, argv), "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_a_flag_and_selector_option_are_the_same(problem_file, capsys):
    by_flag = _select(capsys, problem_file, "--method", "stochastic-greedy", "--budget", 4, "--epsilon", 0.3)
    by_name = _select(capsys, problem_file, "--method", "stochastic-greedy", "--budget", 4, "--selector-option", "epsilon=0.3")
    default = _select(capsys, problem_file, "--method", "stochastic-greedy", "--budget", 4)
    assert by_flag["selected"] == by_name["selected"] and by_flag["params"] == by_name["params"]
    assert by_flag["params"]["epsilon"] == 0.3 and default["params"]["epsilon"] == 0.1
    # Both ways, with the same value: fine; with different values: refused.
    _select(capsys, problem_file, "--method", "stochastic-greedy", "--budget", 4, "--epsilon", 0.3,
            "--selector-option", "epsilon=0.3")
    _one_line_error(capsys, ["select", problem_file, "--method", "stochastic-greedy", "--budget", "4", "--epsilon", "0.3",
                             "--selector-option", "epsilon=0.2"], "given twice with different values")
    # Options of several kinds by name: a bool, a choice, an int.
    drawn = _select(capsys, problem_file, "--method", "leverage", "--selector-option", "draws=6",
                    "--selector-option", "reweight=true", "--selector-option", "solver=dense")
    flagged = _select(capsys, problem_file, "--method", "leverage", "--draws", 6, "--reweight", "--solver", "dense")
    assert drawn["selected"] == flagged["selected"] and drawn["weights"] == flagged["weights"] and drawn["draws"] == 6
    decentral = _select(capsys, problem_file, "--method", "decentralized-leverage", "--budget", 3, "--rounds", 5,
                        "--budget-rule", "share")
    assert decentral["params"]["rounds"] == 5 and decentral["params"]["budget_rule"] == "share"


def test_an_option_the_method_does_not_take_is_refused(problem_file, capsys):
    _one_line_error(capsys, ["select", problem_file, "--method", "greedy", "--budget", "2", "--selector-option", "draws=5"],
                    "--selector-option draws applies to leverage, uniform, not to 'greedy'")
    _one_line_error(capsys, ["select", problem_file, "--method", "greedy", "--budget", "2", "--selector-option", "stride=5"],
                    "--selector-option stride applies to no selector, not to 'greedy'")
    _one_line_error(capsys, ["select", problem_file, "--method", "greedy", "--budget", "2", "--selector-option", "measure"],
                    "--selector-option takes NAME=VALUE")
    _one_line_error(capsys, ["select", problem_file, "--method", "leverage", "--budget", "2", "--rounds", "3"],
                    "--rounds applies to decentralized-leverage, not to 'leverage'")
    # The value is the selector's to check: one line.
    _one_line_error(capsys, ["select", problem_file, "--method", "stochastic-greedy", "--budget", "2",
                             "--selector-option", "epsilon=2"], "'epsilon' parameter must be in the range (0, 1)")
    _one_line_error(capsys, ["select", problem_file, "--method", "greedy", "--budget", "2",
                             "--selector-option", "measure=det"], "det")


def test_solver_auto_is_leaving_the_solver_out(problem_file, capsys):
    plain = _select(capsys, problem_file, "--method", "greedy", "--budget", 3)
    auto = _select(capsys, problem_file, "--method", "greedy", "--budget", 3, "--solver", "auto")
    assert plain["selected"] == auto["selected"]
    _one_line_error(capsys, ["select", problem_file, "--method", "greedy", "--budget", "2", "--solver", "dense"],
                    "--solver applies to leverage, uniform, not to 'greedy'")


def test_name_value_items():
    assert name_value_options(["epsilon=0.2", "sketch-size=8", "measure = trace", "reweight=true"]) == {
        "epsilon": 0.2, "sketch_size": 8, "measure": "trace", "reweight": True}
    assert name_value_options(["draws=3", "draws=4"]) == {"draws": 4}  # a later one wins
    for bad in ("epsilon", "=3"):
        with pytest.raises(ConfigError, match="--selector-option takes NAME=VALUE"):
            name_value_options([bad])


def test_option_pairs():
    assert option_pairs({"b": 1, "a": "x"}, "selector_options") == (("a", "x"), ("b", 1))
    assert option_pairs([("b", 1), ["a", 2]], "k") == (("a", 2), ("b", 1))
    with pytest.raises(ConfigError, match="'k' must be a table"):
        option_pairs(3, "k")
    with pytest.raises(ConfigError, match="once"):
        option_pairs([("a", 1), ("a", 2)], "k")
    with pytest.raises(ConfigError, match=r"'k\.a' must be a number"):
        option_pairs({"a": [1, 2]}, "k", scalar=True)
    assert option_pairs({"a": [1, 2]}, "k") == (("a", [1, 2]),)


# --- the case study: [scenario] selector_options ------------------------------------------------


def test_scenario_options_reach_the_selector():
    from netfeat.scenarios.paper import PaperScenario
    from netfeat.selection import Greedy, LazyGreedy, LeverageSampler, StochasticGreedy
    from netfeat.simulation import selector_for

    sc = PaperScenario(method="stochastic-greedy", selector_options={"epsilon": 0.3})
    sel = selector_for(sc)
    assert isinstance(sel, StochasticGreedy) and sel.epsilon == 0.3 and sel.objective.name == "logdet"
    assert sc.selector_options == (("epsilon", 0.3),) and sc.to_dict()["selector_options"] == {"epsilon": 0.3}
    assert "selector_options" not in PaperScenario().to_dict()  # left out when empty: ids unchanged
    assert PaperScenario(selector_options={}) == PaperScenario()
    # measure by the option, with greedy_measure at its default; logdet greedy still runs lazily.
    assert selector_for(PaperScenario(method="greedy", selector_options={"measure": "trace"})).objective.name == "trace"
    assert isinstance(selector_for(PaperScenario(method="greedy", selector_options={"measure": "logdet"})), LazyGreedy)
    plain = selector_for(PaperScenario(method="greedy", lazy_greedy=False, selector_options={"measure": "logdet"}))
    assert type(plain) is Greedy
    # The old keys, alone or agreeing with the option.
    assert selector_for(PaperScenario(method="greedy", greedy_measure="spectral")).objective.name == "spectral"
    both = PaperScenario(method="greedy", greedy_measure="trace", selector_options={"measure": "trace"})
    assert selector_for(both).objective.name == "trace"
    assert selector_for(PaperScenario(method="decentralized-leverage", selector_options={"hops": 3,
                                                                                          "budget_rule": "share"})).hops == 3
    assert selector_for(PaperScenario(method="decentralized-leverage", hops=4)).hops == 4
    # An option of another selector is carried (a run has several methods) and not given to this one.
    lev = PaperScenario(method="leverage", selector_options={"epsilon": 0.3})
    assert isinstance(selector_for(lev), LeverageSampler) and lev.selector_settings == {}
    assert lev.replace(method="stochastic-greedy").selector_settings == {"measure": "logdet", "epsilon": 0.3}


@pytest.mark.parametrize("kwargs, match", [
    (dict(selector_options={"stride": 2}), "Unknown selector option(s) 'stride' in 'selector_options'"),
    (dict(method="stochastic-greedy", selector_options={"epsilon": 2.0}), "'epsilon' parameter must be in the range"),
    (dict(method="greedy", selector_options={"measure": "det"}), "det"),
    (dict(method="lazy-greedy", selector_options={"measure": "trace"}), "submodular"),
    (dict(method="leverage", selector_options={"draws": [1, 2]}), "'selector_options.draws' must be a number"),
    (dict(selector_options=3), "'selector_options' must be a table"),
    (dict(method="greedy", greedy_measure="trace", selector_options={"measure": "spectral"}),
     "Give the selector's 'measure' once: 'greedy_measure' = 'trace'"),
    (dict(method="decentralized-leverage", hops=3, selector_options={"hops": 1}), "Give the selector's 'hops' once"),
    (dict(method="decentralized-leverage", robots=4, selector_options={"hops": 5}), "selector_options.hops"),
])
def test_scenario_options_are_refused_in_one_line(kwargs, match):
    from netfeat.scenarios.paper import PaperScenario

    with pytest.raises(ConfigError, match=re.escape(match)) as info:
        PaperScenario(**kwargs)
    assert "\n" not in str(info.value)


def test_a_run_refuses_an_option_none_of_its_methods_takes():
    from netfeat.experiments.casestudy.config import config_from_dict

    cfg = config_from_dict({"scenario": {"selector_options": {"epsilon": 0.2}},
                            "run": {"methods": ["leverage", "stochastic-greedy"]}})
    assert [sc.selector_settings.get("epsilon") for sc in cfg.trials()][:2] == [None, 0.2]
    with pytest.raises(ConfigError, match=r"'scenario.selector_options.epsilon' applies to stochastic-greedy, not to "
                                          r"the run's methods \(leverage, greedy, uniform\)"):
        config_from_dict({"scenario": {"selector_options": {"epsilon": 0.2}}})
    with pytest.raises(ConfigError, match="epsilon"):  # a method's value, checked before any trial
        config_from_dict({"scenario": {"selector_options": {"epsilon": 1.5}}, "run": {"methods": ["stochastic-greedy"]}})


def test_run_cli_refuses_a_bad_selector_option(tmp_path, capsys):
    cfg = tmp_path / "bad.toml"
    cfg.write_text('[scenario]\nselector_options = {stride = 2}\n')
    _one_line_error(capsys, ["run", "--config", str(cfg), "--out", str(tmp_path / "out")],
                    "Unknown selector option(s) 'stride'")
    assert not (tmp_path / "out").exists()


def test_a_sweep_grid_over_selector_options():
    from netfeat.experiments.sweep.config import sweep_from_dict, trial_id
    from netfeat.scenarios.paper import PaperScenario

    sweep = sweep_from_dict({"base": "paper", "seeds": [0], "scenario": {"method": "stochastic-greedy", "steps": 2},
                             "grid": {"selector_options": [{"epsilon": 0.1}, {"epsilon": 0.3}]}})
    trials = sweep.trials()
    assert [sc.selector_settings["epsilon"] for sc in trials] == [0.1, 0.3]
    # The id is the scenario's: the same trial spelled in [scenario] has the same id.
    assert trial_id(trials[0]) == trial_id(PaperScenario(method="stochastic-greedy", steps=2,
                                                         selector_options={"epsilon": 0.1}))
    assert trial_id(PaperScenario(method="stochastic-greedy", steps=2)) != trial_id(trials[0])
    with pytest.raises(ConfigError, match=r"grid.selector_options\[0\]"):
        sweep_from_dict({"base": "paper", "seeds": [0], "grid": {"selector_options": [3]}})
    with pytest.raises(ConfigError, match="once"):
        sweep_from_dict({"base": "paper", "seeds": [0], "scenario": {"method": "stochastic-greedy"},
                         "grid": {"selector_options": [{"epsilon": 0.1}, {"epsilon": 0.1}]}})
