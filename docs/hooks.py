"""MkDocs hook: publish the repository files the pages show or link to (the physical-parameter list in
``models/README.md`` and the committed figures and videos under ``experiments/``) without copying them into ``docs/``,
so the site always shows the committed versions and the strict build fails when one of them disappears."""

from __future__ import annotations

import pathlib

from mkdocs.structure.files import File, Files

ROOT = pathlib.Path(__file__).resolve().parent.parent
PUBLISHED = ["models/README.md", "experiments/**/*.png", "experiments/videos/*.gif", "experiments/videos/*.mp4"]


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
