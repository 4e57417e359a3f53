"""The validated inputs that are not fields of an attrs class, declared as data.

Every field of a checked attrs class carries its rule in its validator (the
reference page lists them from the classes themselves). The other inputs,
checked in code paths (the resolver's arguments, the run options of
:mod:`v2i.faults`, the experiment file, the CLI's own syntax), are declared
here, next to nothing: each :class:`InputRule` names the input, states its
rule, gives a value that breaks it, and says how to hand that value to the
real entry point. The message is never written down: :meth:`InputRule.message`
calls the entry point with the value and returns what it raised, so the page
of validated inputs (docs/reference/inputs.rst) shows the message a user gets.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import attrs

from .errors import V2IError


@attrs.frozen(kw_only=True)
class InputRule:
    """One validated input.

    Attributes
    ----------
    parameter : str
        The input as a user writes it (``seed``, ``rsu_outage``, ``--param``).
    where : str
        Where it is given (``"run"``: every run description, ``Simulation``,
        ``v2i run``, TOML rows; ``"experiment"``: an experiment file;
        ``"cli"``: the command line).
    rule : str
        What is accepted.
    example : object
        A value that breaks the rule.
    apply : callable
        ``apply(value)`` hands the value to the real entry point (which
        raises on a bad value).
    """

    parameter: str
    where: str
    rule: str
    example: Any
    apply: Callable[[Any], Any] = attrs.field(repr=False, eq=False)

    def message(self) -> str:
        """The message the entry point gives for :attr:`example` (empty if it accepts it)."""
        try:
            self.apply(self.example)
        except V2IError as e:
            return " ".join(str(e).split())
        return ""


def _run(**kw: Any) -> Any:
    from .resolve import resolve

    return resolve(**kw)


def _experiment(d: dict[str, Any]) -> Any:
    from .experiments.spec import Experiment

    return Experiment.from_dict(d).check()


def _cli(argv: list[str]) -> Any:
    """The CLI's verdict on ``argv`` up to the run (parsing and the checks made before anything runs)."""
    from .cli import CliError, build_parser, config_from_args, parse_params
    from .errors import ConfigError

    args = build_parser().parse_args(argv)
    try:
        if argv[0] == "run":
            parse_params(args.param)
            return config_from_args(args)
    except CliError as e:
        raise ConfigError(str(e)) from None
    return args


def _cli_parse(argv: list[str]) -> Any:
    from .cli import CliError, build_parser
    from .errors import ConfigError

    try:
        return build_parser().parse_args(argv)
    except CliError as e:
        raise ConfigError(str(e)) from None


#: The declared rules, in the order of the page.
RULES: tuple[InputRule, ...] = (
    InputRule(
        parameter="seed",
        where="run",
        rule="an integer >= 0",
        example=-1,
        apply=lambda x: _run(seed=x),
    ),
    InputRule(
        parameter="scenario",
        where="run",
        rule="a Scenario or a registered scenario name",
        example=3.5,
        apply=lambda x: _run(scenario=x),
    ),
    InputRule(
        parameter="traffic",
        where="run",
        rule="a registered traffic backend name (the closest one is suggested) or a TrafficBackend instance",
        example="sumoo",
        apply=lambda x: _run(traffic=x),
    ),
    InputRule(
        parameter="comm",
        where="run",
        rule="a registered comm backend name or a CommBackend instance",
        example="evnt",
        apply=lambda x: _run(comm=x),
    ),
    InputRule(
        parameter="controller",
        where="run",
        rule="a registered controller name or a factory (junction, params, **options) -> Controller",
        example="electon",
        apply=lambda x: _run(controller=x),
    ),
    InputRule(
        parameter="params",
        where="run",
        rule="V2IParams fields, controller parameters, traffic.X / comm.X / protocol.X options or faults, by name",
        example={"dmin": 80},
        apply=lambda x: _run(params=x),
    ),
    InputRule(
        parameter="attack",
        where="run",
        rule="None or a registered attack name (v2i.security.ATTACKS; the closest one is suggested)",
        example="falsfy",
        apply=lambda x: _run(attack=x),
    ),
    InputRule(
        parameter="defence",
        where="run",
        rule="registered defence names (v2i.security.DEFENCES), as a list or comma-separated",
        example="auth,plausability",
        apply=lambda x: _run(defence=x),
    ),
    InputRule(
        parameter="attack.X, defence.X",
        where="run",
        rule="fields of AttackParams / DefenceParams, with an attack / a defence",
        example={"attack.share": 0.1},
        apply=lambda x: _run(params=x),
    ),
    InputRule(
        parameter="duration, step_length",
        where="run",
        rule="the duration is a whole number of traffic steps, and the step no longer than the duration",
        example=(30.0, 0.37),
        apply=lambda x: _run(duration=x[0], step_length=x[1]),
    ),
    InputRule(
        parameter="trace",
        where="run",
        rule="a path whose folder exists and can be written, or a text file open for writing",
        example="/nonexistent/run.jsonl",
        apply=lambda x: _run(trace=x),
    ),
    InputRule(
        parameter="rsu_outage",
        where="run",
        rule="JUNCTION:START-END[,JUNCTION:START-END...], each junction a junction of the scenario",
        example="J99:100-200",
        apply=lambda x: _run(params={"rsu_outage": x}),
    ),
    InputRule(
        parameter="rsu_outage",
        where="run",
        rule="each window ends after it starts (START < END)",
        example="C:300-200",
        apply=lambda x: _run(params={"rsu_outage": x}),
    ),
    InputRule(
        parameter="rsu_outage",
        where="run",
        rule="each window lies within the run, [0, duration]",
        example="C:300-900",
        apply=lambda x: _run(params={"rsu_outage": x}, duration=600),
    ),
    InputRule(
        parameter="radio_blackout",
        where="run",
        rule="START-END[,START-END...], each window within the run and START < END",
        example="60",
        apply=lambda x: _run(params={"radio_blackout": x}),
    ),
    InputRule(
        parameter="disconnect",
        where="run",
        rule="T[,T...], times in s within the run",
        example="soon",
        apply=lambda x: _run(params={"disconnect": x}),
    ),
    InputRule(
        parameter="malformed",
        where="run",
        rule="a rate in messages/s, >= 0 and finite",
        example="-1",
        apply=lambda x: _run(params={"malformed": x}),
    ),
    InputRule(
        parameter="(top-level keys)",
        where="experiment",
        rule="name, seeds, controllers, base, grid, include, description (the closest one is suggested)",
        example={"seed": 3},
        apply=_experiment,
    ),
    InputRule(
        parameter="seeds",
        where="experiment",
        rule="a number of seeds >= 1, or a list of distinct seeds >= 0",
        example={"seeds": 0},
        apply=_experiment,
    ),
    InputRule(
        parameter="grid",
        where="experiment",
        rule="a table of NAME = [values], each a run setting or a parameter, values distinct and not empty",
        example={"grid": {"penetration": []}},
        apply=_experiment,
    ),
    InputRule(
        parameter="include",
        where="experiment",
        rule="a list of tables of NAME = VALUE",
        example={"include": 3},
        apply=_experiment,
    ),
    InputRule(
        parameter="controllers",
        where="experiment",
        rule="a list of controller names (not with a controller grid axis)",
        example={"controllers": "election"},
        apply=_experiment,
    ),
    InputRule(
        parameter="base.seed",
        where="experiment",
        rule="not given: the seeds are the top-level seeds",
        example={"base": {"seed": 1}},
        apply=_experiment,
    ),
    InputRule(
        parameter="--param",
        where="cli",
        rule="NAME=VALUE",
        example=["run", "--param", "d_min"],
        apply=_cli,
    ),
    InputRule(
        parameter="--seed",
        where="cli",
        rule="an integer",
        example=["run", "--seed", "x"],
        apply=_cli_parse,
    ),
    InputRule(
        parameter="(unknown option)",
        where="cli",
        rule="an option of the command (the closest one is suggested)",
        example=["run", "--penetraton", "1"],
        apply=_cli_parse,
    ),
)


__all__ = ["RULES", "InputRule"]
