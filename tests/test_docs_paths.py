"""Every repository path the README and the docs cite exists, and every `#anchor` they link names
a heading of its target file.

A citation is an inline code span that starts with a top-level folder of the repository
(`rust_env/...`, `uam_gym/...`; resolved from the repository root, as the prose reads them) or a
markdown link that is not a URL (resolved from the citing file's folder, as GitHub does). Fenced
code blocks hold commands and trees, not citations, and are skipped. A path ending in `/` must
be a folder; `<name>` placeholders and `*` globs must match at least one file; `{a,b}` expands;
`path::name` (a pytest node) and `path:line` cite the file.
"""

from __future__ import annotations

import itertools
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TOP_LEVEL = ("rust_env/", "uam_gym/", "docs/", "scripts/", "baselines/", "tests/", ".ci/")
PAGES = ["README.md", "baselines/README.md", *sorted(
    str(p.relative_to(ROOT)) for p in (ROOT / "docs").rglob("*.md"))]

FENCE = re.compile(r"^\s*(```|~~~)")
CODE_SPAN = re.compile(r"(`+)(.+?)\1")
# [text](target) or ![alt](target); the text may hold code spans, not brackets.
LINK = re.compile(r"!?\[(?:[^\[\]]|`[^`]*`)*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
PATH_CHARS = re.compile(r"^[\w.\-/*<>{},…]+$")
ENV_ID = re.compile(r"^uam_gym/\w+-v\d+$")  # a Gymnasium id, `uam_gym/UAMResidual-v0`


def prose_lines(text: str) -> list[tuple[int, str]]:
    """(line number, line) outside fenced code blocks."""
    out, fenced = [], False
    for n, line in enumerate(text.splitlines(), 1):
        if FENCE.match(line):
            fenced = not fenced
            continue
        if not fenced:
            out.append((n, line))
    return out


def slug(heading: str) -> str:
    """GitHub's anchor of a heading: markup dropped, lower case, punctuation other than `-` and
    `_` removed, spaces to hyphens."""
    text = re.sub(r"!?\[([^\]]*)\]\([^)]*\)", r"\1", heading)  # links: their text
    text = text.replace("`", "").strip().lower()
    text = re.sub(r"[^\w\- ]", "", text)
    return text.replace(" ", "-")


def anchors(md: Path) -> set[str]:
    seen: dict[str, int] = {}
    out = set()
    for _, line in prose_lines(md.read_text()):
        m = re.match(r"^#{1,6}\s+(.*?)\s*#*\s*$", line)
        if not m:
            continue
        base = slug(m.group(1))
        k = seen.get(base, 0)
        seen[base] = k + 1
        out.add(base if k == 0 else f"{base}-{k}")
    return out


def expand(path: str) -> list[str]:
    """`{a,b}` alternatives; `<name>` and `…` placeholders become globs."""
    parts = re.split(r"(\{[^{}]*\})", path)
    choices = [p[1:-1].split(",") if p.startswith("{") else [p] for p in parts]
    out = []
    for combo in itertools.product(*choices):
        p = "".join(combo)
        p = re.sub(r"<[^<>]*>", "*", p).replace("…", "*").replace("...", "*")
        out.append(p)
    return out


def missing(base: Path, path: str) -> str | None:
    """Why `path` (relative to `base`) does not exist, or None when it does."""
    want_dir = path.endswith("/")
    for p in expand(path.rstrip("/") or "."):
        if any(c in p for c in "*?["):
            hits = list(base.glob(p))
            if not hits:
                return "matches nothing"
            if want_dir and not any(h.is_dir() for h in hits):
                return "matches no folder"
        else:
            target = base / p
            if not target.exists():
                return "does not exist"
            if want_dir and not target.is_dir():
                return "is not a folder"
    return None


def citations():
    """(page, line, kind, path, anchor): every code-span path and every local link."""
    for page in PAGES:
        for n, line in prose_lines((ROOT / page).read_text()):
            for m in LINK.finditer(line):
                target = m.group(1)
                if re.match(r"^[a-z][a-z0-9+.\-]*:", target):  # https:, mailto:
                    continue
                path, _, anchor = target.partition("#")
                yield page, n, "link", path, anchor
            for m in CODE_SPAN.finditer(line):
                span = m.group(2).strip()
                if not span.startswith(TOP_LEVEL):
                    continue
                token = span.split()[0]
                token = token.split("::")[0]
                token = re.sub(r":\d+(-\d+)?$", "", token).rstrip(".,;:)")
                if PATH_CHARS.match(token) and not ENV_ID.match(token):
                    yield page, n, "code", token, ""


def test_every_cited_repository_path_exists():
    bad = []
    for page, n, kind, path, _ in citations():
        if not path:
            continue  # a same-page anchor
        base = ROOT if kind == "code" else (ROOT / page).parent
        why = missing(base, path)
        if why:
            bad.append(f"{page}:{n}: {path} ({kind}) {why}")
    assert not bad, f"{len(bad)} cited paths missing:\n" + "\n".join(bad)


def test_every_anchor_names_a_heading_of_its_target():
    bad = []
    cache: dict[Path, set[str]] = {}
    for page, n, kind, path, anchor in citations():
        if kind != "link" or not anchor:
            continue
        target = ((ROOT / page).parent / path).resolve() if path else ROOT / page
        if path and (target.is_dir() or target.suffix != ".md"):
            target = target / "README.md" if target.is_dir() else target
        if not target.is_file() or target.suffix != ".md":
            continue  # a missing target is the path test's to report
        if target not in cache:
            cache[target] = anchors(target)
        if anchor not in cache[target]:
            rel = target.relative_to(ROOT)
            bad.append(f"{page}:{n}: #{anchor} is no heading of {rel}")
    assert not bad, f"{len(bad)} anchors name no heading:\n" + "\n".join(bad)


def test_slugs_follow_githubs_rule():
    assert slug("5. Arbitrary-time backstepping controller (E13\u2013E17)") == (
        "5-arbitrary-time-backstepping-controller-e13e17")
    assert slug("Actuation and sensing (scenario `actuation`, `sensing`)") == (
        "actuation-and-sensing-scenario-actuation-sensing")
    assert slug("The literal post-t_a law (the paper as printed)") == (
        "the-literal-post-t_a-law-the-paper-as-printed")
    assert expand("uam_gym/envs/{single,sb3}.py") == [
        "uam_gym/envs/single.py", "uam_gym/envs/sb3.py"]
    assert expand("levels/<level>/s<seed>.zip") == ["levels/*/s*.zip"]
