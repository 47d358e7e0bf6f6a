"""The CLI under generated input: every sub-command, with generated files, option values and
paths. Whatever the input: an exit code from the documented set, never 1 (a bug), no
traceback, nothing left behind on failure, and no existing file changed without --force."""

from pathlib import Path

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from mmtrack.cli.app import app
from mmtrack.errors import EXIT_CODES

runner = CliRunner()
DOCUMENTED = set(EXIT_CODES) - {1}

text_content = st.one_of(
    st.text(max_size=300),
    st.sampled_from(
        [
            "x,y,theta,q1,q2,q3,q4,q5,q6,gripper\n0,0,0,0,-2,1.9,-1.5,-1.57,0,0\n",
            "t,x,y,theta\n0,0,0,0\n1,1,0,0\n",
            "points: []\n",
            "points:\n  - {x: 0, y: 0, theta: 0, q: [0, 0, 0, 0, 0, 0], gripper: 0}\n",
            "{}",
            "[1, 2, 3]",
            "columns: {x: [0, 1e300], y: [0, 0], theta: [0, 0]}\n",
            "\ufeffx,y,theta\n",
            "a: &a [*a]\n",
            "\x89HDF\r\n\x1a\n garbage",
        ]
    ),
)
suffixes = st.sampled_from([".csv", ".yaml", ".json", ".h5", ""])
options = st.lists(
    st.sampled_from(
        [
            ["--set", "retime.dt=0"],
            ["--set", "retime.gridpoints=abc"],
            ["--set", "nope=1"],
            ["--set", "retime=[1]"],
            ["--robot", "nobot"],
            ["--json"],
            ["-q"],
            ["--rate", "-1"],
            ["--what", "everything"],
            ["--format", "xml"],
            ["--shape", "zigzag"],
            ["--set", "row_spacing=-1"],
        ]
    ),
    max_size=2,
)


@given(
    command=st.sampled_from(["plan", "simulate", "export", "compare", "report", "generate"]),
    content=text_content,
    suffix=suffixes,
    extra=options,
    existing=st.booleans(),
)
@settings(
    max_examples=60,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
def test_generated_input_never_breaks_the_cli(
    tmp_path_factory, command, content, suffix, extra, existing
):
    folder = Path(tmp_path_factory.mktemp("fuzz"))
    source = folder / f"input{suffix}"
    source.write_text(content, encoding="utf-8", errors="surrogatepass")
    output = folder / ("out.yaml" if command == "generate" else "out.h5")
    if existing:
        output.write_bytes(b"precious")
    args = [command]
    if command != "generate":
        args.append(str(source))
    args += ["-o", str(output)]
    for option in extra:
        args += option
    before = {p.name: p.read_bytes() for p in folder.iterdir()}
    result = runner.invoke(app, args)
    assert result.exit_code in DOCUMENTED, (args, result.exit_code, result.output[-2000:])
    assert "Traceback" not in result.output, result.output[-2000:]
    after = {p.name for p in folder.iterdir()}
    if result.exit_code != 0:
        assert after == set(before), (args, after - set(before))  # nothing left behind
    if existing:
        assert output.read_bytes() == b"precious", args  # no --force: never replaced
