"""The PDF file of a report: its pages drawn in interleaved parts (two processes at once
where two CPUs are free), joined in page order, and given an outline.

* :func:`render_workers`, :data:`RENDER_PARTS`: how many processes draw, into how many
  parts (fixed, so the bytes do not depend on the processes);
* :func:`render_groups` (the parts, forked children beside this process),
  :func:`join_parts`, :func:`with_outline` (bookmarks: one per section, appendix sections
  nested under "Appendix").

:meth:`~mpc_docking.report.builder.ReportBuilder.render` puts them together.
"""

from __future__ import annotations

import io
import os
import re
from collections.abc import Callable, Mapping, Sequence
from typing import Any

__all__ = ["RENDER_PARTS", "join_parts", "render_groups", "render_workers", "with_outline"]

RENDER_PARTS = 2
"""Interleaved page groups a report is drawn in (fixed, so the bytes do not depend on the
number of processes)."""


def render_workers() -> int:
    """Processes that draw a report's pages: ``MPC_DOCKING_REPORT_WORKERS`` if set (1 turns
    the parallel drawing off), else ``min(2, CPUs available)``; 1 where fork is missing."""
    if not hasattr(os, "fork"):
        return 1
    env = os.environ.get("MPC_DOCKING_REPORT_WORKERS", "").strip()
    if env:
        try:
            return max(1, int(env))
        except ValueError:
            return 1
    try:
        cpus = len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        cpus = os.cpu_count() or 1
    return max(1, min(2, cpus))


def render_groups(render_pages: Callable[[list[int]], bytes], groups: list[list[int]], *,
                  parallel: bool) -> list[bytes]:
    """PDFs of ``groups`` (``render_pages`` draws the pages of one): ``groups[1:]`` in forked
    children while this process draws ``groups[0]`` (``parallel``), else all here; a failed
    child's group is redrawn here."""
    children: list[tuple[int, int, list[int]]] = []
    for g in groups[1:] if parallel else []:
        read_fd, write_fd = os.pipe()
        try:
            pid = os.fork()
        except OSError:
            os.close(read_fd)
            os.close(write_fd)
            break
        if pid == 0:  # the child: draw, send, leave without any cleanup of the parent's
            code = 1
            try:
                os.close(read_fd)
                data = render_pages(g)
                with os.fdopen(write_fd, "wb") as pipe:
                    pipe.write(data)
                code = 0
            finally:
                os._exit(code)
        os.close(write_fd)
        children.append((pid, read_fd, g))
    parts = [render_pages(groups[0])]
    for pid, read_fd, g in children:
        with os.fdopen(read_fd, "rb") as pipe:
            data = pipe.read()
        _, status = os.waitpid(pid, 0)
        parts.append(data if status == 0 and data.startswith(b"%PDF")
                     else render_pages(g))
    parts += [render_pages(g) for g in groups[1 + len(children):]]
    return parts


def join_parts(parts: list[bytes], order: list[tuple[int, int]],
               metadata: Mapping[str, Any]) -> bytes:
    """One PDF of ``parts``' pages in ``order`` (``(part, page within it)``), with
    ``metadata`` (entries that are None left out)."""
    if len(parts) == 1:
        return parts[0]
    import pypdf

    readers = [pypdf.PdfReader(io.BytesIO(p)) for p in parts]
    writer = pypdf.PdfWriter()
    for k, j in order:
        writer.add_page(readers[k].pages[j])
    writer.add_metadata({f"/{k}": v for k, v in metadata.items() if v is not None})
    out = io.BytesIO()
    writer.write(out)
    return out.getvalue()


def with_outline(pdf: bytes, sections: Sequence[tuple[str, int]]) -> bytes:
    """The PDF with an outline (bookmarks): one entry per section ``(title, page number from
    1)``, appendix sections (``A.1 ...``) nested under "Appendix"; the viewer opens with the
    outline shown.

    matplotlib's PdfPages writes no outline, so pypdf adds it (deterministically: no
    dates, no random file identifier).
    """
    import pypdf

    reader = pypdf.PdfReader(io.BytesIO(pdf))
    writer = pypdf.PdfWriter(clone_from=reader)
    appendix = None
    for name, number in sections:
        parent = None
        if re.match(r"[A-Z]\.\d", name):
            if appendix is None:
                appendix = writer.add_outline_item(title="Appendix", page_number=number - 1)
            parent = appendix
        writer.add_outline_item(title=name, page_number=number - 1, parent=parent)
    writer.page_mode = "/UseOutlines"
    out = io.BytesIO()
    writer.write(out)
    return out.getvalue()
