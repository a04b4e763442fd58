"""A planner name typed on the command line is named with its flag, a hint, and exit 2; rich
never turns ``module:Class`` into an emoji."""

from tidyplan.cli.app import main


def test_misspelt_cli_planner(capsys):
    assert main(["run", "tests/data/golden/golden-00.yaml", "--planner", "mtcs"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("tidyplan: error: --planner mtcs: did you mean 'mcts'?") and "\n" not in err


def test_missing_module_is_printed_verbatim(capsys):
    assert main(["run", "tests/data/golden/golden-00.yaml", "--planner", "nomod:X"]) == 2
    err = capsys.readouterr().err
    assert "--planner nomod:X:" in err and "No module named 'nomod'" in err
