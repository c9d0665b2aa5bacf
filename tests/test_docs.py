"""The generated documentation is current with the block definitions."""

from quadtrack.orchestration.analysis.variables import (
    README,
    readme_with_variables,
    variables_markdown,
)


def test_readme_variable_tables_are_current():
    text = README.read_text()
    assert readme_with_variables(text) == text, \
        "run: python -m quadtrack.orchestration.analysis.variables"


def test_every_contract_variable_is_documented():
    md = variables_markdown()
    for name in ("rho_d", "lam1", "k4", "filter_wn", "d2_mode", "variant", "scale", "x_phase",
                 "U1", "target_az", "psi_dot", "b"):
        assert f"`{name}`" in md
