"""The operator page in real headless Chromium, driven by Playwright, against `hri run`."""

import contextlib
import os
import subprocess
import time

import httpx
import numpy as np
import pytest

from tests.support import ARTIFACTS, HRI, free_port

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--enable-unsafe-swiftshader",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]
TOKEN = "browser-test-token-0123456789"

pytestmark = [pytest.mark.browser, pytest.mark.slow, pytest.mark.timeout(420)]


@pytest.fixture(scope="module")
def console(tmp_path_factory):
    if not os.path.exists(CHROMIUM):
        pytest.fail(f"{CHROMIUM} is missing: run scripts/setup.sh (it installs Debian's chromium)")
    port, viser_port = free_port(), free_port()
    env = {**os.environ, "HRI_TOKEN": TOKEN, "HRI_DATA_DIR": str(tmp_path_factory.mktemp("data"))}
    # The server's output goes to a file, never to an undrained pipe (a full pipe would block
    # whichever server thread logs next); it is kept with the test's artifacts.
    (ARTIFACTS / "browser").mkdir(parents=True, exist_ok=True)
    log_path = ARTIFACTS / "browser" / "hri_run.log"
    log_file = log_path.open("w")
    proc = subprocess.Popen(
        [
            HRI,
            "run",
            "--port",
            str(port),
            "--viser-port",
            str(viser_port),
            "--width",
            "160",
            "--height",
            "120",
        ],
        env=env,
        stdout=log_file,
        stderr=subprocess.STDOUT,
        text=True,
    )
    base = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + 60
    while True:
        try:
            if httpx.get(f"{base}/api/health", timeout=1).status_code == 200:
                break
        except httpx.HTTPError:
            pass
        if proc.poll() is not None or time.monotonic() > deadline:
            proc.kill()
            log_file.close()
            pytest.fail(f"hri run did not come up:\n{log_path.read_text()}")
        time.sleep(0.2)
    yield base
    proc.terminate()
    try:
        proc.wait(timeout=15)
    except subprocess.TimeoutExpired:
        proc.kill()
    log_file.close()


def status(base: str) -> dict:
    return httpx.get(f"{base}/api/status", timeout=5).json()


def wait_until(predicate, timeout_s: float, what: str):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(0.1)
    pytest.fail(f"timed out waiting for {what}")


@contextlib.contextmanager
def _page(
    console: str,
    *,
    with_3d_view: bool = False,
    chromium_args: tuple[str, ...] = (),
    permissions: tuple[str, ...] = (),
    **context_options,
):
    """A headless Chromium tab on the operator page, and the page errors it reports. Without
    the 3D view (the default) its address is refused: viser's software WebGL would take the
    CPU the rest of the page and the console need on a 2-core machine."""
    from playwright.sync_api import sync_playwright

    with sync_playwright() as pw:
        browser = pw.chromium.launch(
            executable_path=CHROMIUM, args=[*CHROMIUM_ARGS, *chromium_args], headless=True
        )
        context = browser.new_context(**{"viewport": {"width": 1280, "height": 900}, **context_options})
        if permissions:
            context.grant_permissions(list(permissions))
        if not with_3d_view:
            viser_port = httpx.get(f"{console}/api/ui-config", timeout=5).json()["viser_port"]
            context.route(f"http://127.0.0.1:{viser_port}/**", lambda route: route.abort())
        page = context.new_page()
        errors: list[str] = []
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.goto(f"{console}/?token={TOKEN}")
        assert "token=" not in page.url  # the token leaves the address bar
        try:
            page.wait_for_function(
                "document.getElementById('fps').textContent.includes('fps')", timeout=60_000
            )
        except Exception:
            pytest.fail(f"the operator page never showed a status; page errors: {errors}")
        try:
            yield page, errors
        finally:
            browser.close()


def test_the_3d_view_shows_the_cloud_and_has_its_own_controls(console):
    """The viser view in the page: the point cloud reaches it and is drawn; its own e-stop
    button engages the latch; its drive controls appear only once the tab has entered the
    token, and its release button clears the latch."""
    from playwright.sync_api import TimeoutError as PlaywrightTimeoutError

    out_dir = ARTIFACTS / "browser"
    out_dir.mkdir(parents=True, exist_ok=True)
    with _page(console, with_3d_view=True, viewport={"width": 1280, "height": 800}) as (page, errors):
        view = page.frame_locator("#view")
        view.locator("canvas").first.wait_for(state="visible", timeout=60_000)
        wait_until(lambda: (status(console)["viewer"] or {}).get("clients", 0) >= 1, 30, "a viser client")
        sent_before = status(console)["viewer"]["frames_sent"]
        wait_until(
            lambda: status(console)["viewer"]["frames_sent"] > sent_before + 5, 30, "point cloud frames"
        )
        time.sleep(2.0)  # let WebGL draw a few frames before the screenshot
        shot = page.locator("#view").screenshot(path=str(out_dir / "console.png"), timeout=120_000)
        import cv2

        pixels = cv2.imdecode(np.frombuffer(shot, np.uint8), cv2.IMREAD_COLOR)
        assert pixels.std() > 10, "the 3D view looks blank"

        view.get_by_role("button", name="EMERGENCY STOP").click()
        wait_until(lambda: status(console)["estop"], 5, "the e-stop from the 3D view")
        page.wait_for_selector("#estop.engaged", timeout=15_000)  # the page shows it too

        # The 3D view's own drive controls appear only once this tab has entered the token.
        assert view.get_by_role("button", name="Forward").count() == 0
        view.get_by_role("textbox").first.fill("not the token")
        view.get_by_role("button", name="Unlock controls").click()
        view.get_by_text("Wrong token.").wait_for(timeout=10_000)
        view.get_by_role("textbox").first.fill(TOKEN)
        view.get_by_role("button", name="Unlock controls").click()
        # On a loaded 2-core machine the viser page (software WebGL) can leave one click
        # pending past its timeout; releasing is idempotent, so click again until it lands.
        release = view.get_by_role("button", name="Release e-stop")
        deadline = time.monotonic() + 90
        force = False
        while status(console)["estop"] and time.monotonic() < deadline:
            try:  # after a timeout, click without waiting for the page to look settled
                release.click(timeout=15_000, force=force)
            except PlaywrightTimeoutError:
                force = True
                continue
            time.sleep(0.5)
        wait_until(lambda: not status(console)["estop"], 5, "the release from the 3D view")
        assert view.get_by_role("button", name="Forward").count() == 1
    assert not errors, errors


def test_operator_drives_and_stops_the_robot(console):
    """The page's own controls: hold Forward and the robot drives, release it and it stops;
    the emergency stop latches against a held Forward; a typed command is answered."""
    with _page(console, viewport={"width": 1280, "height": 800}) as (page, errors):
        # Hold the forward button: the robot moves; release it: the robot stops.
        start = status(console)["pose"]
        forward = page.locator("#btn-forward").bounding_box()
        assert forward is not None
        page.mouse.move(forward["x"] + forward["width"] / 2, forward["y"] + forward["height"] / 2)
        page.mouse.down()
        # hold until the base has driven for a few samples (on a loaded 2-core machine the
        # page's first teleop message was seen to take over 1.2 s); 8 s at most
        speeds: list[float] = []
        deadline = time.monotonic() + 8.0
        while time.monotonic() < deadline and sum(v > 0 for v in speeds) < 5:
            time.sleep(0.1)
            speeds.append(status(console)["velocity"]["linear_mps"])
        page.mouse.up()
        assert max(speeds) == pytest.approx(0.3), speeds
        wait_until(lambda: status(console)["velocity"]["linear_mps"] == 0.0, 2, "the stop on release")
        end = status(console)["pose"]
        moved = np.hypot(end["x_m"] - start["x_m"], end["y_m"] - start["y_m"])
        assert moved > 0.05, f"robot moved only {moved:.3f} m"

        # EMERGENCY STOP: velocity is zero and stays zero while teleop keeps sending.
        page.locator("#estop").click()
        wait_until(lambda: status(console)["estop"], 5, "the e-stop")
        page.mouse.move(forward["x"] + forward["width"] / 2, forward["y"] + forward["height"] / 2)
        page.mouse.down()
        before = status(console)["pose"]
        for _ in range(8):
            time.sleep(0.15)
            s = status(console)
            assert s["estop"] is True
            assert s["velocity"] == {"linear_mps": 0.0, "angular_radps": 0.0}
        page.mouse.up()
        after = status(console)["pose"]
        assert np.hypot(after["x_m"] - before["x_m"], after["y_m"] - before["y_m"]) < 0.01
        # 15 s: on a loaded 2-core machine the page's polling was seen to starve past 5 s
        page.wait_for_selector("#estop.engaged", timeout=15_000)
        page.screenshot(path=str(ARTIFACTS / "browser" / "estop.png"))

        # A typed command is parsed, answered and shown.
        page.locator("#release").click()
        wait_until(lambda: not status(console)["estop"], 5, "the release")
        page.locator("#command-text").fill("where is the coffee mug?")
        page.locator("#command-form button[type=submit]").click()
        page.wait_for_function(
            "document.getElementById('command-reply').textContent.includes('where the coffee mug is')",
            timeout=60_000,
        )
        assert "BEING_LOCATED" in page.locator("#command-cfr").text_content()
        page.locator("#estop").click()
        wait_until(lambda: status(console)["estop"], 5, "the e-stop")
        page.locator("#release").click()
        wait_until(lambda: not status(console)["estop"], 5, "the release")
        # the devices of the home and their states are in the status bar
        assert page.locator("#devices").text_content() == "lamp off · kitchen light off · dining light off"
        # and what the robot knows the objects from (no semantic map here: the simulator's truth)
        assert page.locator("#knowledge").text_content() == "objects: ground truth"
    assert not errors, errors


def test_operator_labels_what_a_command_should_have_meant(console, tmp_path):
    """The dialogue log: a wrong parse corrected, a refused correction explained, a right one
    confirmed, and the labels downloaded as JSONL that the trainer reads."""
    from dialogue.nlu.data import read_jsonl

    with _page(console, accept_downloads=True) as (page, errors):
        before = int(page.locator("#label-count").text_content())

        def say(text: str):
            page.locator("#command-text").fill(text)
            page.locator("#command-form button[type=submit]").click()
            entry = page.locator("#dialogue li").filter(has_text=f"you: {text}").first
            entry.wait_for(timeout=60_000)
            return page.locator(f'#dialogue li[data-seq="{entry.get_attribute("data-seq")}"]')  # this one

        entry = say("where is the coffee mug?")
        assert "BEING_LOCATED" in entry.locator(".cfr").text_content()
        entry.get_by_role("button", name="correct").click()
        editor = entry.locator("textarea")
        assert "BEING_LOCATED" in editor.input_value()  # starts from what the parser said
        assert entry.locator(".label-text").input_value() == "where is the coffee mug?"  # for a misheard word
        editor.fill('LOCATING(sought_entity:"the moon")')
        entry.get_by_role("button", name="Save label").click()
        entry.locator(".label-state.error").wait_for(timeout=15_000)
        assert "is not words of the sentence" in entry.locator(".label-state").text_content()
        editor.fill('LOCATING(sought_entity:"the coffee mug")')
        entry.get_by_role("button", name="Save and do").click()  # the robot acts on the label
        page.wait_for_function(
            "[...document.querySelectorAll('.label-state')].some(e => e.textContent.includes('(corrected)'))",
            timeout=15_000,
        )
        assert entry.locator(".cfr").text_content() == 'LOCATING(sought_entity:"the coffee mug")'
        assert entry.locator("textarea").is_hidden()
        page.wait_for_function(
            "document.getElementById('command-cfr').textContent.startsWith('LOCATING(')", timeout=30_000
        )
        assert "coffee mug" in page.locator("#command-reply").text_content()

        assert "BEING_LOCATED" in entry.locator(".was").text_content()  # what the parser had said
        entry = say("where is the book?")
        entry.get_by_role("button", name="right").click()
        entry.locator(".label-state").filter(has_text="saved as label").wait_for(timeout=15_000)
        page.wait_for_function(
            f"document.getElementById('label-count').textContent === '{before + 2}'", timeout=15_000
        )  # the count comes with the status
        page.screenshot(path=str(ARTIFACTS / "browser" / "labels.png"))

        # A command given elsewhere (another tab, a script, the 3D view's box) is listed too.
        httpx.post(f"{console}/api/command", json={"text": "where is the banana?"},
                   headers={"Authorization": f"Bearer {TOKEN}"}, timeout=60)  # fmt: skip
        page.locator("#dialogue li").filter(has_text="you: where is the banana?").wait_for(timeout=30_000)
        assert page.locator("#dialogue li").filter(has_text="you: where is the book?").count() == 1  # once

        # Retrain needs the corpus this console was not started with: it says so
        page.locator("#retrain").click()
        page.wait_for_function(
            "document.getElementById('retrain-state').textContent.includes('--nlu-corpus')", timeout=15_000
        )

        with page.expect_download() as download:
            page.locator("#export-jsonl").click()
        path = tmp_path / "labels.jsonl"
        download.value.save_as(path)
    assert not errors, errors
    labels = read_jsonl(path)
    assert [c.text for c in labels][-2:] == ["where is the coffee mug?", "where is the book?"]
    assert labels[-2].command_frames()[0].frame == "Locating"
    listed = httpx.get(
        f"{console}/api/annotations/commands", headers={"Authorization": f"Bearer {TOKEN}"}, timeout=5
    ).json()
    assert listed["count"] == before + 2 and listed["items"][0]["corrected"] is False


def test_push_to_talk_in_the_page_is_heard_and_done(console, tmp_path):
    """Hold Talk: the page's WebAudio capture (Chromium's fake microphone playing an espeak-ng
    WAV), 16 kHz int16 chunks over the WebSocket, recognised and acted on; the reply is shown."""
    from dialogue.audio import Audio, write_wav
    from dialogue.tts import EspeakTts

    speech = EspeakTts().synthesize("where is the book", sample_rate_hz=16000)
    # Chromium's fake microphone plays the file in a loop from a phase of its own: held for a
    # loop and a half, the capture holds the words once whole (and maybe a word of the loop's edge)
    rate = speech.sample_rate_hz
    words = np.asarray(speech.samples, dtype=np.int16)
    samples = np.concatenate([np.zeros(rate // 4, np.int16), words, np.zeros(3 * rate, np.int16)])
    wav = tmp_path / "where_is_the_book.wav"
    write_wav(wav, Audio(samples, speech.sample_rate_hz))
    args = ("--use-fake-ui-for-media-stream", "--use-fake-device-for-media-stream",
            f"--use-file-for-fake-audio-capture={wav}", "--autoplay-policy=no-user-gesture-required")  # fmt: skip
    with _page(console, chromium_args=args, permissions=("microphone",)) as (page, errors):
        talk = page.locator("#ptt").bounding_box()
        assert talk is not None
        page.mouse.move(talk["x"] + talk["width"] / 2, talk["y"] + talk["height"] / 2)
        page.mouse.down()
        page.wait_for_function(
            "document.getElementById('command-reply').textContent === 'listening…'", timeout=10_000
        )
        time.sleep((samples.size + words.size) / rate + 0.3)
        page.mouse.up()
        page.wait_for_function(
            "/^(robot|error):/.test(document.getElementById('command-reply').textContent)", timeout=60_000
        )
        heard = page.locator("#command-text").get_attribute("placeholder")
        reply = page.locator("#command-reply").text_content()
        entry = page.locator("#dialogue li").filter(has_text="you (voice):").first
        try:
            entry.wait_for(timeout=15_000)
        except Exception:
            pytest.fail(
                f"no voice exchange in the log: {page.locator('#dialogue').inner_text()!r}; {heard} {reply}"
            )
        cfr = entry.locator(".cfr").text_content()
        # the labels' line says how many labelled sentences the recogniser now expects (the
        # labelling test before this one may have left some)
        page.wait_for_function(
            "/expects [0-9]+ labelled sentences?\\)/.test(document.getElementById('asr-lm').textContent)",
            timeout=10_000,
        )
    assert not errors, errors
    assert "where is the book" in heard, (heard, reply)
    assert "the book" in reply and "BEING_LOCATED" in cfr, (heard, reply, cfr)


def test_the_operator_labels_a_room_and_downloads_the_frames(console, tmp_path):
    """Room labels: the floor plan's rooms are suggested, Label keeps the camera's frames as
    the room named, Stop ends the range, and the download is a dataset the trainer reads."""
    import zipfile

    from perception.scene.dataset import load_dataset

    with _page(console, accept_downloads=True) as (page, errors):
        suggested = page.locator("#room-names option").evaluate_all("os => os.map(o => o.value)")
        assert suggested == ["dining", "kitchen", "living room"]
        page.locator("#room-name").fill("living room")
        page.locator("#room-start").click()
        page.wait_for_function(
            "/labelling as living room: [2-9]/.test(document.getElementById('room-state').textContent)",
            timeout=30_000,
        )
        assert page.locator("#room-start").is_hidden() and page.locator("#room-name").is_disabled()
        page.locator("#room-stop").click()
        page.wait_for_function(
            "document.getElementById('room-state').textContent.startsWith('labelled: living room ')",
            timeout=15_000,
        )
        count = int(page.locator("#room-count").text_content())
        assert count >= 2
        with page.expect_download() as download:
            page.locator("#export-rooms").click()
        archive = tmp_path / "room-labels.zip"
        download.value.save_as(archive)
    assert not errors, errors
    zipfile.ZipFile(archive).extractall(tmp_path / "out")
    dataset = load_dataset(tmp_path / "out" / "room-labels")
    assert dataset.classes == ("living room",) and len(dataset) == count


def test_the_operator_runs_the_granny_annie_use_case_from_the_page(console):
    """Run Granny Annie (typed, to leave the CPU to the sim): the page follows the run through
    the status, lists each request with its score as it is scored, and Cancel stops it (during
    the second request, a fetch)."""
    with _page(console) as (page, errors):
        # this console's camera (160x120, looking down) cannot see faces: the page says why
        page.locator("#scenario-name").select_option("welcoming")
        assert page.locator("#scenario-spoken").is_hidden()  # visitors are not spoken to
        page.locator("#scenario-start").click()
        page.wait_for_function(
            "document.getElementById('scenario-state').textContent.startsWith('not started')", timeout=20_000
        )
        assert "--people" in page.locator("#scenario-state").inner_text()
        page.locator("#scenario-name").select_option("granny")
        page.locator("#scenario-spoken").uncheck()
        page.locator("#scenario-start").click()
        page.wait_for_function(
            "document.getElementById('scenario-state').textContent.startsWith('running')", timeout=20_000
        )
        assert page.locator("#scenario-start").is_disabled()
        # the first request, "where is the banana", is answered and scored
        page.wait_for_function("document.querySelectorAll('#scenario-tasks li').length >= 1", timeout=120_000)
        first = page.locator("#scenario-tasks li").first.inner_text()
        assert "where is the banana" in first and "2/2" in first, first
        assert "understood, told where" in first
        page.locator("#scenario-tasks").screenshot(path=str(ARTIFACTS / "browser" / "granny.png"))
        page.locator("#scenario-cancel").click()
        page.wait_for_function(
            "document.getElementById('scenario-state').textContent.startsWith('cancelled')", timeout=60_000
        )
        assert (
            page.locator("#scenario-cancel").is_hidden() and not page.locator("#scenario-start").is_disabled()
        )
    assert not errors, errors
    assert status(console)["scenario"]["state"] == "cancelled"
