"""MkDocs hooks: publish the repository files the pages show or link to (the physical-parameter list in
``models/README.md`` and the committed figures and videos under ``experiments/``) without copying them into
``docs/``, so the site always shows the committed versions and the strict build fails when one of them
disappears.

The pages link those files by their place in the repository (``../experiments/results/fig6_swing.png`` from
``docs/evaluation.md``), so that the links work where most people read the pages, in the repository browser;
``on_page_markdown`` rewrites such a link to the file's place in the site, where ``experiments/`` sits beside
the pages."""

from __future__ import annotations

import pathlib
import posixpath
import re

from mkdocs.structure.files import File, Files

ROOT = pathlib.Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"
PUBLISHED = ["models/README.md", "experiments/**/*.png", "experiments/videos/*.gif", "experiments/videos/*.mp4"]
LINK = re.compile(r"(\]\()([^)#\s]+)")


def on_files(files: Files, config) -> Files:
    for pattern in PUBLISHED:
        for path in sorted(ROOT.glob(pattern)):
            files.append(
                File(
                    path.relative_to(ROOT).as_posix(),
                    src_dir=str(ROOT),
                    dest_dir=config["site_dir"],
                    use_directory_urls=config["use_directory_urls"],
                )
            )
    return files


def site_link(target: str, page_file: pathlib.Path, page_uri: str) -> str:
    """The link ``target`` of the page at ``page_file`` (its site path ``page_uri``) as the site needs it: a
    repository file outside ``docs/`` (published by ``on_files`` at its repository path) is linked by that path,
    relative to the page; every other target is left as it is."""
    if "://" in target or target.startswith(("mailto:", "/")):
        return target
    resolved = (page_file.parent / target).resolve()
    if resolved.is_relative_to(DOCS) or not resolved.is_relative_to(ROOT):
        return target
    repo_path = resolved.relative_to(ROOT).as_posix()
    return posixpath.relpath(repo_path, posixpath.dirname(page_uri) or ".")


def on_page_markdown(markdown: str, page, config, files) -> str:
    page_file = pathlib.Path(page.file.abs_src_path)
    return LINK.sub(lambda m: m.group(1) + site_link(m.group(2), page_file, page.file.src_uri), markdown)
