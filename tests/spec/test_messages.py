"""The error messages a new user met: a hint for a misplaced key (and its expressions still
checked), the cause before its knock-on errors, a did-you-mean for an undeclared name, and
a YAML problem repeated on many lines said once with its count."""

from __future__ import annotations

from tests.helpers import cli, write_spec


def problems(tmp_path, text: str) -> list[str]:
    result = cli("check", write_spec(tmp_path, text))
    assert result.exit_code == 2, result.output
    assert "Traceback" not in result.output
    return [ln for ln in result.stderr.splitlines() if ln and not ln.startswith("warning:")]


def test_top_level_holonomic_points_to_constraints_and_its_expressions_are_checked(tmp_path):
    lines = problems(tmp_path, "coordinates: [x, y]\nholonomic: ['x^2 + y**2 - 1']\n")
    assert len(lines) == 2, lines
    assert lines[0].endswith(":2: holonomic: unknown key 'holonomic' at the top level; "
                             "did you mean 'constraints.holonomic'? (write it under "
                             "`constraints:`, indented)")
    assert ":2: holonomic[0]: operator '^' is not allowed (use ** for powers)" in lines[1]


def test_misplaced_simulate_key_gets_its_section(tmp_path):
    (line,) = problems(tmp_path, "coordinates: [x]\nt_end: 5\n")
    assert "did you mean 'simulate.t_end'?" in line


def test_missing_coordinates_is_reported_before_its_knock_on_errors(tmp_path):
    lines = problems(tmp_path, "parameters: {m: 1}\nmass: [m, m]\n")
    assert "coordinates: is required" in lines[0]
    assert "mass: diagonal mass needs 0 entries" in lines[1]


def test_undeclared_name_gets_a_did_you_mean(tmp_path):
    (line,) = problems(tmp_path, "coordinates: [x, y]\nforces: ['0', '-yy']\n")
    assert line.endswith(":2: forces[1]: undeclared name 'yy'; did you mean 'y'?")
    (line,) = problems(tmp_path, "coordinates: [x, y]\nforces: ['0', '-zzz']\n")
    assert line.endswith("undeclared name 'zzz'")  # nothing close: no guess


def test_many_aliases_are_reported_once_with_a_count(tmp_path):
    text = "coordinates: [x]\na: &a [1]\n" + "".join(f"b{i}: *a\n" for i in range(25))
    lines = problems(tmp_path, text)
    assert len(lines) == 2, lines
    assert lines[0].endswith(":2: yaml: anchors (&name) are not allowed")
    assert lines[1].endswith(":3: yaml: aliases (*name) are not allowed (25 times, on lines "
                             "3, 4, 5, 6, 7, ...)")


def test_a_dissipation_that_is_not_a_quadratic_form_is_warned_about():
    """A Rayleigh function is a quadratic form in the velocities; `th_dot**3` or
    `1/th_dot` was accepted without a word (and 1/th_dot failed only at t = 0). They stay
    allowed (a power-law drag), with a warning naming the field and its line; a quadratic
    form with position-dependent coefficients gets none."""
    from cdyn.engine.spec.document import load_spec_text

    def warnings(D: str) -> list[str]:
        text = ("coordinates: [th]\nparameters: {c: 0.1}\nkinetic_energy: \"th_dot**2/2\"\n"
                f"dissipation: \"{D}\"\ninitial: {{q: {{th: 0.1}}, q_dot: {{th: 0.2}}}}\n")
        return [w for w in load_spec_text(text, "d.yaml").warnings if "dissipation" in w]

    for D in ("th_dot**3", "1/th_dot", "c*th_dot"):
        found = warnings(D)
        assert len(found) == 1 and "d.yaml:4: dissipation: not a quadratic form" in found[0]
    for D in ("c*th_dot**2/2", "c*(1 + sin(th)**2)*th_dot**2/2"):
        assert warnings(D) == []
