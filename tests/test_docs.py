"""The docs a user reads first stay true: the CLI reference is the CLI's, the README is short,
the public API is what ``__all__`` says."""

from pathlib import Path

import mmtrack
from mmtrack.cli.reference import markdown

ROOT = Path(__file__).resolve().parents[1]


def test_cli_reference_is_generated_from_the_cli():
    committed = (ROOT / "docs" / "cli.md").read_text()
    assert committed == markdown(), (
        "docs/cli.md is stale: python -m mmtrack.cli.reference > docs/cli.md"
    )


def test_readme_is_task_first_and_short():
    text = (ROOT / "README.md").read_text()
    assert len(text.splitlines()) <= 200
    assert text.index("bash .ci/run") < text.index("## The pipeline")
    for link in ("docs/plan-format.md", "docs/controllers.md", "benchmarks/RESULTS.md"):
        assert link in text and (ROOT / link).is_file()


def test_public_api():
    assert set(mmtrack.__all__) == {
        "__version__",
        "load_run",
        "retime_plan",
        "run_statistics",
        "simulate",
    }
    for name in mmtrack.__all__:
        assert getattr(mmtrack, name) is not None
    assert (ROOT / "mmtrack" / "py.typed").is_file()


def test_config_schemas_are_generated_from_the_configs():
    from mmtrack.jobs.schemas import SCHEMAS, schema_folder, schema_text

    for name in SCHEMAS:
        committed = (schema_folder() / f"{name}.schema.json").read_text()
        assert committed == schema_text(name), f"stale: python -m mmtrack.jobs.schemas ({name})"


def test_cli_examples_name_files_that_ship():
    """Every shipped file an example of ``mmtrack CMD -h`` names exists (the outputs it
    writes and the user's own plan.yaml aside)."""
    import re

    from mmtrack.cli.help import EXAMPLES

    named = set()
    for text in EXAMPLES.values():
        for token in re.findall(r"(?:trajectories|configs|examples)/[\w./*-]+", text):
            named.add(token)
    assert named
    for token in named:
        if token.startswith("examples/bags/"):  # made by the script that ships beside them
            assert (ROOT / "examples" / "make_example_bags.py").exists()
            continue
        assert list(ROOT.glob(token)), f"a -h example names {token}: no such file ships"


def test_every_file_the_readme_and_docs_name_ships():
    """A path in README.md or docs/*.md (trajectories/…, configs/…, examples/…, benchmarks/…)
    names a file of the repository (globs match one); generated outputs aside."""
    import glob
    import re

    pattern = (
        r"(?<![\w./-])((?:trajectories|configs|examples|benchmarks|docs|mmtrack|tests)/[\w./*-]+)"
    )
    missing = []
    for doc in [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]:
        for token in re.findall(pattern, doc.read_text()):
            token = token.rstrip(".,)")
            if token.startswith(("examples/bags", "benchmarks/results")) or re.fullmatch(
                r"mmtrack/\d+", token
            ):
                continue  # generated, or a file schema's name
            found = [p for base in (ROOT, ROOT / "mmtrack") for p in glob.glob(str(base / token))]
            if not found:
                missing.append(f"{doc.name}: {token}")
    assert not missing, missing
