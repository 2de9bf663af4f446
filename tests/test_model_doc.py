"""docs/model.md is the model's reference: every ``docs/model.md §n`` or ``docs/model.md decision n`` cited anywhere
in the source tree must name a heading of that page, and the page keeps MODEL.md's numbering (§0–§9, decisions
1–14), so that a reference written against MODEL.md still lands on its subject."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "model.md"
#: Where citations may stand (``service`` joins when it exists).
SCANNED = ("sim", "monitor", "service", "epg", "bench", "tests", "docs", "README.md")
SUFFIXES = {".py", ".md", ".rst", ".txt", ".toml"}

_NUMBER = r"\d+(?:\.\d+)*"
_SEP = r"(?:\s*,\s*|\s+and\s+|\s+)"
_REF = rf"(?:§{_NUMBER}(?:\s*[–-]\s*{_NUMBER})?|decisions?\s+\d+(?:{_SEP}\d+)*)"
#: A citation: the page's path and one or more references (``§3.2``, ``§1.2–1.4``, ``decisions 5 and 10``).
CITATION = re.compile(rf"docs/model\.md(?P<refs>(?:{_SEP}{_REF})+)")
SECTION_REF = re.compile(rf"§(?P<start>{_NUMBER})(?:\s*[–-]\s*(?P<end>{_NUMBER}))?")
DECISION_REF = re.compile(rf"decisions?\s+(?P<numbers>\d+(?:{_SEP}\d+)*)")
#: MODEL.md's style ("MODEL.md 3.2") carried over without the section sign: ambiguous, so refused.
BARE_NUMBER = re.compile(r"docs/model\.md\s+\d")
SECTION_HEADING = re.compile(rf"^#{{1,6}}\s+§(?P<number>{_NUMBER})\b")
DECISION_HEADING = re.compile(r"^#{1,6}\s+Decision\s+(?P<number>\d+)\b")

#: MODEL.md's numbering, which the page keeps.
MODEL_MD_SECTIONS = ("0", "1", "1.1", "1.2", "1.3", "1.4", "1.5", "1.6", "2", "2.1", "2.2", "2.3", "2.4", "2.5", "3",
                     "3.1", "3.2", "3.3", "3.4", "3.5", "3.6", "4", "5", "6", "7", "8", "9")
MODEL_MD_DECISIONS = tuple(str(n) for n in range(1, 15))


def references(refs: str) -> set[str]:
    """The headings a citation's reference text names: ``§3.2``, ``decision 4``; a range ``§1.2–1.4`` (or
    ``§1.2–4``) names every section between its ends."""
    out = set()
    for m in SECTION_REF.finditer(refs):
        start = [int(x) for x in m["start"].split(".")]
        if m["end"] is None:
            out.add("§" + m["start"])
            continue
        end = [int(x) for x in m["end"].split(".")]
        end = start[: len(start) - len(end)] + end  # "§1.2–4" ends at 1.4
        if len(end) == len(start) and end[:-1] == start[:-1] and end[-1] >= start[-1]:
            out.update("§" + ".".join(map(str, [*start[:-1], k])) for k in range(start[-1], end[-1] + 1))
        else:
            out.update({"§" + m["start"], "§" + ".".join(map(str, end))})
    for m in DECISION_REF.finditer(refs):
        out.update(f"decision {n}" for n in re.findall(r"\d+", m["numbers"]))
    return out


def citations(text: str) -> set[str]:
    """Every heading that the citations of docs/model.md in ``text`` name."""
    return {ref for m in CITATION.finditer(text) for ref in references(m["refs"])}


def headings(text: str) -> set[str]:
    """The page's citable headings: ``§n`` and ``decision n``."""
    out = set()
    for line in text.splitlines():
        if m := SECTION_HEADING.match(line):
            out.add("§" + m["number"])
        elif m := DECISION_HEADING.match(line):
            out.add(f"decision {m['number']}")
    return out


def source_files() -> list[Path]:
    files = []
    for name in SCANNED:
        path = ROOT / name
        if path.is_file():
            files.append(path)
        elif path.is_dir():
            files.extend(p for p in sorted(path.rglob("*")) if p.is_file() and p.suffix in SUFFIXES
                         and "__pycache__" not in p.parts)
    return [p for p in files if p.resolve() != Path(__file__).resolve()]


@pytest.fixture(scope="module")
def cited() -> dict[str, list[str]]:
    """Citation → where it stands (file:line)."""
    out: dict[str, list[str]] = {}
    for path in source_files():
        for number, line in enumerate(path.read_text(encoding="utf-8", errors="replace").splitlines(), 1):
            for ref in citations(line):
                out.setdefault(ref, []).append(f"{path.relative_to(ROOT)}:{number}")
    return out


def test_every_cited_section_and_decision_has_a_heading(cited):
    known = headings(DOC.read_text(encoding="utf-8"))
    missing = {ref: where for ref, where in cited.items() if ref not in known}
    assert not missing, "docs/model.md has no heading for: " + "; ".join(
        f"{ref} (cited at {', '.join(where)})" for ref, where in sorted(missing.items()))


def test_the_code_cites_the_page(cited):
    """The scan finds the code's citations (a broken pattern would find none and pass the test above vacuously)."""
    assert sum(len(where) for where in cited.values()) >= 40
    assert {"§3.5", "§3.2", "decision 2", "decision 4"} <= set(cited)


def test_citations_carry_the_section_sign():
    bare = [f"{path.relative_to(ROOT)}:{number}: {line.strip()}" for path in source_files()
            for number, line in enumerate(path.read_text(encoding="utf-8", errors="replace").splitlines(), 1)
            if BARE_NUMBER.search(line)]
    assert not bare, "write docs/model.md §n (or decision n), not a bare number: " + "; ".join(bare)


def test_the_page_keeps_model_md_numbering():
    known = headings(DOC.read_text(encoding="utf-8"))
    want = {"§" + s for s in MODEL_MD_SECTIONS} | {f"decision {d}" for d in MODEL_MD_DECISIONS}
    assert not want - known, f"docs/model.md lacks MODEL.md's {sorted(want - known)}"


PAGE = "docs/" + "model.md"  # spelled apart, so that the scan above does not read this file's examples


@pytest.mark.parametrize(("text", "named"), [
    (f"({PAGE} §3.2)", {"§3.2"}),
    (f"({PAGE} §2.1, decision 1)", {"§2.1", "decision 1"}),
    (f"({PAGE} §1.2–1.4)", {"§1.2", "§1.3", "§1.4"}),
    (f"{PAGE} §2.2-4.", {"§2.2", "§2.3", "§2.4"}),
    (f"({PAGE} §3.2, decisions 5 and 10)", {"§3.2", "decision 5", "decision 10"}),
    (f"{PAGE} decision 4: load from 10 A", {"decision 4"}),
    (f"(see README and {PAGE})", set()),
    (f"{PAGE} §9, pitfall 1", {"§9"}),
])
def test_citation_forms(text, named):
    assert citations(text) == named


def test_a_missing_heading_is_found():
    page = "## §1 Topology\n### §1.1 Bodies\n### Decision 3 — voltage\n"
    assert headings(page) == {"§1", "§1.1", "decision 3"}
    assert citations(f"{PAGE} §1.2 and decision 4") - headings(page) == {"§1.2", "decision 4"}
