"""A page opened in headless Chromium, with what it reports while it loads:
console errors and warnings, page errors, failed requests, and every
request it makes (the page tests check that it makes none but itself)."""

from __future__ import annotations

from contextlib import contextmanager
from dataclasses import dataclass, field


@dataclass
class WatchedPage:
    page: object
    problems: list[str] = field(default_factory=list)
    requests: list[str] = field(default_factory=list)


@contextmanager
def watched_page(chromium, url: str, width: int = 1200, height: int = 900):
    """The page at ``url``, loaded, in a browser context of its own closed afterwards."""
    context = chromium.new_context(viewport={"width": width, "height": height})
    page = context.new_page()
    watched = WatchedPage(page)
    page.on("console", lambda message: message.type in ("error", "warning") and watched.problems.append(message.text))
    page.on("pageerror", lambda error: watched.problems.append(str(error)))
    page.on("requestfailed", lambda request: watched.problems.append(f"failed: {request.url}"))
    page.on("request", lambda request: watched.requests.append(request.url))
    try:
        page.goto(url, wait_until="load")
        yield watched
    finally:
        context.close()
