"""The fitted spec (`cdyn fit --write-spec OUT.yaml`): the spec's text with its
``parameters`` section rewritten in block style, the fitted parameters at their estimates
with their standard errors as comments, every other parameter as the spec wrote it. The
rest of the file is kept line for line.
"""

from __future__ import annotations

from cdyn.engine.spec.yaml_source import parse_spec_text


def fitted_spec_text(text: str, source: str, estimates: dict[str, float],
                     standard_errors: dict[str, float | None]) -> str:
    """``text`` with the estimates as parameter values (see the module).

    Parameters
    ----------
    text : str
        The spec's text (the run's ``spec_text``).
    estimates, standard_errors : dict of str to float
        By parameter name; a standard error of None: not identifiable.
    """
    _, root = parse_spec_text(text, source)
    node = root.items["parameters"]
    lines = text.splitlines()
    start = root.key_lines["parameters"] - 1
    later = sorted(line - 1 for key, line in root.key_lines.items() if line - 1 > start)
    end = later[0] if later else len(lines)
    while end > start + 1 and (not lines[end - 1].strip()
                               or lines[end - 1].lstrip().startswith("#")):
        end -= 1  # comments and blank lines before the next section stay
    out = ["parameters:"]
    for name, child in node.items.items():
        if name in estimates:
            se = standard_errors.get(name)
            note = f"standard error {se:.3g}" if se is not None else \
                "not identifiable from the data"
            out.append(f"  {name}: {estimates[name]!r}  # fitted by cdyn fit: {note}")
        else:
            value = f"'{child.text}'" if child.quoted else child.text
            out.append(f"  {name}: {value}")
    return "\n".join(lines[:start] + out + lines[end:]) + "\n"
