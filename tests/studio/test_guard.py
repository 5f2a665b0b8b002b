"""Only the user drives the studio (issue 21): a real ``robosculpt studio`` on 127.0.0.1, spoken to
with raw HTTP requests and a websocket client written from viser's wire format (tests/oracles/wire.py).

* a foreign ``Host`` (DNS rebinding), a foreign ``Origin`` on the websocket (cross-site websocket
  hijacking), no token or a wrong one: 403, page and websocket alike, one line each on stderr;
* malformed websocket messages: one line each on stderr, no traceback, and the studio serves on;
* the page's saves land in the studio's folder (--save-as's), not in the process's current folder;
  a relative name that leads out of it is refused; an absolute path typed in the page is honoured.
"""

from __future__ import annotations

import asyncio
import time
import urllib.error
import urllib.request
from pathlib import Path

import pytest
import viser
from oracles.processes import start_studio
from oracles.wire import MALFORMED, ViserPage, status

pytestmark = pytest.mark.subprocess
SUBPROTOCOL = f"viser-v{viser.__version__}"
WRONG = "0" * 48


@pytest.fixture(scope="module")
def served(tmp_path_factory):
    """(studio, saves folder, elsewhere folder, stderr file): the studio started in ``elsewhere``, saving in ``saves``."""
    folder = tmp_path_factory.mktemp("guard")
    saves, elsewhere = folder / "saves", folder / "elsewhere"
    saves.mkdir()
    elsewhere.mkdir()
    log = folder / "stderr.txt"
    with open(log, "w") as err:
        studio = start_studio(
            "task1", "--port", "0", "--seconds", "600", "--save-as", str(saves / "design"), stderr=err, cwd=elsewhere
        )
    try:
        yield studio, saves, elsewhere, log
    finally:
        studio.proc.terminate()
        studio.proc.communicate(timeout=60)
    assert "Traceback" not in log.read_text()


def _lines(log: Path) -> list[str]:
    return log.read_text().splitlines()


def _new_lines(log: Path, before: int, expected: int, timeout: float = 20.0) -> list[str]:
    """The lines written after the first ``before``, once there are ``expected`` (and a moment more, to see no extra)."""
    deadline = time.monotonic() + timeout
    while len(_lines(log)) < before + expected and time.monotonic() < deadline:
        time.sleep(0.1)
    time.sleep(0.5)
    return _lines(log)[before:]


def _cases(port: int, token: str) -> list[tuple[str, dict, int]]:
    own, cookie = f"http://127.0.0.1:{port}", f"robosculpt-studio-{port}={token}"
    ws = {"websocket": True, "subprotocol": SUBPROTOCOL}
    return [
        # the page
        ("page with the token", {"target": f"/?token={token}"}, 200),
        ("page as localhost", {"target": f"/?token={token}", "host": f"localhost:{port}"}, 200),
        ("page as [::1]", {"target": f"/?token={token}", "host": f"[::1]:{port}"}, 200),
        ("page, Host without port", {"target": f"/?token={token}", "host": "127.0.0.1"}, 200),
        ("page with the cookie", {"cookie": cookie}, 200),
        ("page without token", {}, 403),
        ("page, wrong token", {"target": f"/?token={WRONG}"}, 403),
        ("page, two tokens", {"target": f"/?token={token}&token={WRONG}"}, 403),
        ("page, wrong cookie", {"cookie": f"robosculpt-studio-{port}={WRONG}"}, 403),
        ("page, another port's cookie", {"cookie": f"robosculpt-studio-{port + 1}={token}"}, 403),
        ("page, foreign Host", {"target": f"/?token={token}", "host": f"evil.example:{port}"}, 403),
        ("page, Host a subdomain", {"target": f"/?token={token}", "host": f"127.0.0.1.evil.example:{port}"}, 403),
        ("page, Host another port", {"target": f"/?token={token}", "host": f"127.0.0.1:{port + 1}"}, 403),
        ("page, foreign Origin", {"target": f"/?token={token}", "origin": "http://evil.example"}, 403),
        # the websocket
        ("websocket with the token", {"target": f"/?token={token}", "origin": own, **ws}, 101),
        ("websocket with the cookie", {"cookie": cookie, "origin": f"http://localhost:{port}", **ws}, 101),
        ("websocket, foreign Origin", {"target": f"/?token={token}", "origin": "http://evil.example", **ws}, 403),
        ("websocket, foreign Origin, cookie", {"cookie": cookie, "origin": "http://evil.example", **ws}, 403),
        ("websocket, Origin another port", {"cookie": cookie, "origin": f"http://127.0.0.1:{port + 1}", **ws}, 403),
        ("websocket, Origin https", {"cookie": cookie, "origin": f"https://127.0.0.1:{port}", **ws}, 403),
        ("websocket, no Origin", {"target": f"/?token={token}", **ws}, 403),
        ("websocket, no token", {"origin": own, **ws}, 403),
        ("websocket, wrong token", {"target": f"/?token={WRONG}", "origin": own, **ws}, 403),
        (
            "websocket, DNS rebinding",
            {"target": f"/?token={token}", "host": f"evil.example:{port}", "origin": f"http://evil.example:{port}", **ws},
            403,
        ),
    ]


def test_foreign_host_foreign_origin_and_a_missing_token_are_refused(served):
    studio, _, _, log = served
    before = len(_lines(log))
    cases = _cases(studio.port, studio.token)
    got = {name: status(studio.port, **kwargs) for name, kwargs, _ in cases}
    assert got == {name: expected for name, _, expected in cases}
    refused = [name for name, _, expected in cases if expected == 403]
    lines = _new_lines(log, before, len(refused))
    assert len(lines) == len(refused), lines
    assert all(line.startswith("robosculpt: studio: refused a ") and line.endswith("(403)") for line in lines), lines
    assert any("Origin 'http://evil.example' is not this server's" in line for line in lines)
    assert any("Host 'evil.example:" in line for line in lines)


def test_the_token_page_sets_a_strict_cookie_and_the_bare_page_is_refused(served):
    studio, _, _, _ = served
    with urllib.request.urlopen(studio.url, timeout=20) as reply:
        assert b"<title>Viser</title>" in reply.read()
        cookie = reply.headers["Set-Cookie"]
    assert cookie.split(";")[0] == f"robosculpt-studio-{studio.port}={studio.token}"
    assert {"HttpOnly", "SameSite=Strict", "Path=/"} <= {part.strip() for part in cookie.split(";")[1:]}
    with pytest.raises(urllib.error.HTTPError) as refused:
        urllib.request.urlopen(f"http://127.0.0.1:{studio.port}/", timeout=20)
    assert refused.value.code == 403


async def _send_garbage(port: int, token: str) -> None:
    for frame in MALFORMED:
        async with ViserPage(port, token) as page:
            await page.ws.send(frame)
            await page.read(seconds=1.0)
    async with ViserPage(port, token) as page:  # messages that decode but that the GUI cannot apply
        await page.send({"type": "GuiUpdateMessage", "uuid": page.uuid("rate (Hz)"), "updates": {"value": "fast"}})
        await page.send({"type": "GuiUpdateMessage", "uuid": page.uuid("rate (Hz)"), "updates": {"nope": 1}})
        await page.update("task", "no such task")
        await page.update("q1 joint1", float("nan"))
        await page.read(seconds=2.0)


def test_malformed_messages_are_one_line_each_and_it_serves_on(served):
    studio, saves, _, log = served
    before = len(_lines(log))
    asyncio.run(_send_garbage(studio.port, studio.token))
    lines = _new_lines(log, before, len(MALFORMED) + 4)
    assert len(lines) == len(MALFORMED) + 4, lines
    assert all(line.startswith("robosculpt: studio: ") for line in lines), lines
    assert sum("dropped a websocket connection after a malformed message" in line for line in lines) == len(MALFORMED)
    assert any("ignored a change of the task" in line and "KeyError" in line for line in lines), lines
    assert any("ignored a change of joint 1" in line and "outside the joint's slider" in line for line in lines), lines
    # and it serves on: a page connects, gets the whole GUI and saves
    assert asyncio.run(_save_urdf(studio, "after_garbage"))[0] == "saved"
    assert (saves / "after_garbage.urdf").is_file()


async def _save_urdf(studio, name: str) -> tuple[str, str]:
    async with ViserPage(studio.port, studio.token) as page:
        await page.update("save as", name)
        await page.update("Save URDF", True)
        return await page.notification()


def test_saves_stay_in_the_studio_folder_unless_a_path_is_typed(served):
    studio, saves, elsewhere, _ = served
    (saves / "sub").mkdir()
    (saves / "link").symlink_to(elsewhere, target_is_directory=True)

    def save(name: str) -> tuple[str, str]:
        return asyncio.run(_save_urdf(studio, name))

    title, body = save("named")  # a name: in the studio's folder, not the process's current folder
    assert (title, body) == ("saved", f"wrote {saves / 'named.urdf'}")
    assert (saves / "named.urdf").is_file() and not (elsewhere / "named.urdf").exists()
    assert save("sub/inner") == ("saved", f"wrote {saves / 'sub' / 'inner.urdf'}")
    for escape in ("../outside", "link/sneaky", "sub/../../outside"):
        title, body = save(escape)
        assert title == "not saved" and "leads out of the studio's folder" in body and str(saves) in body, body
    assert not (saves.parent / "outside.urdf").exists() and not (elsewhere / "sneaky.urdf").exists()
    typed = elsewhere / "typed"  # a path the user typed in full: where it says
    assert save(str(typed)) == ("saved", f"wrote {typed}.urdf")
    assert Path(f"{typed}.urdf").is_file()
