"""The VLM planner against a real (scripted) OpenAI-compatible HTTP server on 127.0.0.1."""

from __future__ import annotations

import http.server
import json
import logging
import math
import time

import numpy as np
import pytest

from imaginenav.core.errors import PlannerInputError
from imaginenav.core.geometry import RelativePose
from imaginenav.core.protocols import Option, Planner
from imaginenav.core.types import Intrinsics, View
from imaginenav.planners.vlm import VLMPlanner, VLMPlannerConfig, free_space_ahead
from imaginenav.vlm.client import VLMBudgetExceeded, VLMConfig
from imaginenav.vlm.testing import HANG, Reply, decode_data_url, image_urls, message_texts

# Every test runs with the fake key in KEY_ENV (the ``fake_key`` fixture of tests/conftest.py).
pytestmark = pytest.mark.usefixtures("fake_key")


def make_options(rng: np.random.Generator, free_index: int = 3) -> list[Option]:
    """Six options 60 degrees apart; only ``free_index`` has free space (max range) ahead."""
    intrinsics = Intrinsics.from_hfov(64, 64, 79)
    options = []
    for index in range(6):
        depth = rng.uniform(0.6, 1.2, size=(64, 64)).astype(np.float32)
        if index == free_index:
            depth[:] = 5.0
        view = View(
            rgb=rng.integers(0, 256, size=(64, 64, 3), dtype=np.uint8),
            depth=depth,
            intrinsics=intrinsics,
            camera_to_world=np.eye(4),
        )
        pose = RelativePose.along(math.radians(60.0 * index), 1.5 + 0.1 * index, math.radians(60.0 * index - 15.0))
        options.append(Option(view=view, pose=pose))
    return options


@pytest.fixture
def make_planner(server, key_env):
    """``make_planner(**vlm_overrides)``: a VLMPlanner on the scripted server."""

    def make(planner_options: dict | None = None, **vlm_overrides) -> VLMPlanner:
        settings = dict(
            base_url=server.url,
            model="test-vlm-mini",
            api_key_env=key_env,
            timeout_s=2.0,
            max_retries=2,
            backoff_base_s=0.01,
            backoff_max_s=0.05,
        )
        settings.update(vlm_overrides)
        return VLMPlanner(VLMPlannerConfig(vlm=VLMConfig(**settings), **(planner_options or {})))

    return make


@pytest.fixture
def options():
    return make_options(np.random.default_rng(7))


def test_request_carries_model_goal_options_one_stitched_image_and_answer_format(server, options, make_planner, fake_key):
    server.reply(
        '{"Reason": "a bedroom door is visible", "Choice": 3}',
        usage={"prompt_tokens": 3000, "completion_tokens": 40, "total_tokens": 3040},
    )
    planner = make_planner({"show_poses": True})
    assert isinstance(planner, Planner) and planner.needs_semantics is False  # it reads pixels only
    decision = planner.choose("bed", options)

    assert (decision.choice, decision.fallback) == (2, False)
    assert decision.reason == "a bedroom door is visible"
    assert decision.raw["replies"] == ['{"Reason": "a bedroom door is visible", "Choice": 3}']
    assert decision.usage["calls"] == 1 and decision.usage["prompt_tokens"] == 3000
    assert decision.usage["completion_tokens"] == 40
    assert len(server.requests) == 1
    request = server.received[0]
    assert request.path == "/v1/chat/completions"
    assert request.body["model"] == "test-vlm-mini"
    assert request.headers["authorization"] == f"Bearer {fake_key}"
    (prompt,) = message_texts(request.body)
    assert "bed" in prompt
    assert "Your choice should first be based on discovering navigation targets" in prompt
    assert '"Reason"' in prompt and '"Choice"' in prompt and "1 to 6" in prompt
    lines = {line.split(":")[0]: line for line in prompt.splitlines() if line.startswith("Option ")}
    assert sorted(lines) == [f"Option {k}" for k in range(1, 7)]
    for index, option in enumerate(options):
        line = lines[f"Option {index + 1}"]
        heading = (60.0 * index - 15.0 + 180.0) % 360.0 - 180.0  # as built, wrapped to (-180, 180]
        assert f"dx {option.pose.dx:+.2f} m".replace("-0.00", "+0.00") in line
        assert f"dy {option.pose.dy:+.2f} m" in line
        assert f"heading {heading:+.0f} deg" in line
    urls = image_urls(request.body)
    assert len(urls) == 1
    image = decode_data_url(urls[0])
    stitched = planner.stitch(options)
    assert image.size == (stitched.shape[1], stitched.shape[0])
    assert np.array_equal(np.asarray(image.convert("RGB")), stitched)
    assert stitched.shape[1] > 3 * 64 and stitched.shape[0] > 2 * 64  # a 3x2 grid with headers


_RULE_AND_FORMAT = (
    "Your choice should first be based on discovering navigation targets, followed by the potential of unexplored "
    "areas. If a view shows a bed, choose that view. Otherwise choose the view most likely to lead to a bed: think "
    "about which room type usually contains a bed, and prefer open floor, doorways and corridors leading to unexplored "
    "space over walls, corners and dead ends.\n"
    "\n"
    "Answer with only a JSON object in exactly this format, with no other text:\n"
    '{"Reason": "<one or two sentences>", "Choice": <the option number, from 1 to 4>}\n'
)
_OPTION_LINES = "Options:\nOption 1\nOption 2\nOption 3\nOption 4\n\n"


@pytest.mark.parametrize(
    ("imagined", "description"),
    [
        (
            True,
            "The image shows 4 imagined views, arranged in a grid. Each view is what you would see after moving to "
            "one candidate waypoint; its header gives the option number.\n",
        ),
        (
            False,
            "The image shows 4 views of your surroundings as you see them now, each looking in another direction, "
            "arranged in a grid. Choosing a view sends you a few metres along it; its header gives the option number.\n",
        ),
    ],
    ids=["imagined-views", "current-views"],
)
def test_exact_prompt_and_image_of_each_ablation(server, options, make_planner, imagined, description):
    """What the model receives, to the character and the pixel: the imagined-views template, or the
    current-views one (no-imagination), option lines with one number, tiles headed by that number only."""
    from dataclasses import replace

    from imaginenav.vlm.stitch import stitch_options

    # Four of six offered (as after the agent's filters): numbered 1..4, whatever their labels say.
    offered = [replace(o, label=f"{k}", imagined=imagined) for k, o in zip((2, 3, 5, 6), options[1:3] + options[4:6])]
    server.reply('{"Reason": "door", "Choice": 2}')
    decision = make_planner().choose("bed", offered)
    assert decision.choice == 1 and not decision.fallback
    (prompt,) = message_texts(server.received[0].body)
    expected = (
        "You are a robot exploring an indoor environment to find a bed. You cannot see it yet.\n"
        + description
        + "\n"
        + _OPTION_LINES
        + _RULE_AND_FORMAT
    )
    assert prompt == expected
    (url,) = image_urls(server.received[0].body)
    sent = np.asarray(decode_data_url(url).convert("RGB"))
    assert np.array_equal(sent, stitch_options([o.view.rgb for o in offered], ["1", "2", "3", "4"]))


def test_show_poses_puts_each_relative_pose_in_its_line_and_tile(make_planner, options):
    from imaginenav.vlm.stitch import format_pose_label, stitch_options

    plain, posed = make_planner(), make_planner({"show_poses": True})
    assert plain.config.show_poses is False  # the paper's: option labels only
    line = posed.build_prompt("bed", options).splitlines()
    assert "Option 2: dx -1.39 m, dy +0.80 m, heading +45 deg (1.60 m away)" in line  # 1.6 m at 60° to the left
    assert "and the waypoint's position relative to you now" in posed.build_prompt("bed", options)
    labels = [format_pose_label(k + 1, o.pose) for k, o in enumerate(options)]
    assert np.array_equal(posed.stitch(options), stitch_options([o.view.rgb for o in options], labels))
    assert not np.array_equal(posed.stitch(options), plain.stitch(options))


def test_mixed_imagined_and_current_options_are_refused(make_planner, options):
    from dataclasses import replace

    mixed = [options[0], replace(options[1], imagined=False)]
    with pytest.raises(PlannerInputError, match="mix imagined and current views"):
        make_planner().build_prompt("bed", mixed)


def test_prompt_hashes_are_the_templates_sha256(make_planner):
    import hashlib

    from imaginenav.core.protocols import UsesPrompts
    from imaginenav.vlm.client import load_prompt

    planner = make_planner()
    assert isinstance(planner, UsesPrompts)
    hashes = planner.prompt_hashes()
    assert hashes["choose_view.txt"] == hashlib.sha256(load_prompt("choose_view.txt").encode()).hexdigest()
    assert set(hashes) == {"choose_view.txt", "choose_current_view.txt", "choose_view_correction.txt"}


def test_reply_in_code_fence(server, options, make_planner):
    server.reply('Here you go:\n```json\n{"Reason": "kitchen ahead", "Choice": "5"}\n```')
    decision = make_planner().choose("chair", options)
    assert (decision.choice, decision.fallback, decision.reason) == (4, False, "kitchen ahead")


def test_reply_with_prose_and_think_block_around_json(server, options, make_planner):
    server.reply(
        "<think>Option 2 {maybe}? No.</think>I looked at all six views. "
        '{"reason": "the sofa {grey} is in view 1", "choice": "Option 1"} Hope this helps!'
    )
    decision = make_planner().choose("sofa", options)
    assert (decision.choice, decision.fallback) == (0, False)
    assert decision.reason == "the sofa {grey} is in view 1"


def test_out_of_range_choice_is_asked_again_once_then_falls_back_to_free_space(server, options, make_planner):
    server.reply('{"Reason": "r", "Choice": 9}').reply('{"Reason": "r", "Choice": 0}')
    decision = make_planner().choose("toilet", options)
    assert len(server.requests) == 2
    assert decision.fallback is True
    assert decision.choice == 3  # the only option whose depth band reads max range
    assert decision.reason.startswith("fallback:")
    assert "out of range" in decision.reason
    assert decision.raw["replies"] == ['{"Reason": "r", "Choice": 9}', '{"Reason": "r", "Choice": 0}']
    assert len(decision.raw["errors"]) == 2
    assert decision.usage["calls"] == 2
    # The re-ask shows the model its own answer and a short correction, with the same image.
    messages = server.requests[1]["messages"]
    assert [m["role"] for m in messages] == ["user", "assistant", "user"]
    assert messages[1]["content"] == '{"Reason": "r", "Choice": 9}'
    assert "out of range" in messages[2]["content"] and "1 to 6" in messages[2]["content"]
    assert image_urls(server.requests[1]) == image_urls(server.requests[0])


def test_bad_reply_then_good_reply_after_the_reask(server, options, make_planner):
    server.reply("I would go left.").reply('{"Reason": "corridor", "Choice": 6}')
    decision = make_planner().choose("plant", options)
    assert (decision.choice, decision.fallback) == (5, False)
    assert decision.usage["calls"] == 2 and len(decision.raw["errors"]) == 1


def test_non_json_reply_twice_falls_back(server, options, make_planner):
    server.reply("The best option is the one on the left.").reply("Sorry, option three.")
    decision = make_planner().choose("tv_monitor", options)
    assert decision.fallback and decision.choice == 3
    assert "no JSON object" in decision.reason
    assert "tv monitor" in message_texts(server.requests[0])[0]


def test_rate_limit_then_success_is_retried(server, options, make_planner):
    server.fail(429, "Rate limit reached", headers={"Retry-After": "0"}).reply('{"Reason": "x", "Choice": 2}')
    decision = make_planner().choose("chair", options)
    assert (decision.choice, decision.fallback) == (1, False)
    assert len(server.requests) == 2
    assert decision.usage["attempts"] == 2 and decision.usage["calls"] == 1


def test_timeout_retries_then_recorded_fallback(server, options, make_planner):
    for _ in range(2):
        server.reply('{"Reason": "late", "Choice": 1}', delay_s=2.0)
    planner = make_planner(timeout_s=0.5, max_retries=1)
    start = time.perf_counter()
    decision = planner.choose("bed", options)
    elapsed = time.perf_counter() - start
    assert len(server.requests) == 2  # the first attempt and one retry
    assert decision.fallback and decision.choice == 3
    assert "timeout" in decision.reason
    assert "timeout" in decision.raw["errors"][0]
    assert decision.usage["attempts"] == 2
    assert elapsed < 5.0


def test_server_errors_and_client_errors(server, options, make_planner):
    # 5xx is retried until the retries are spent; then a fallback.
    for _ in range(3):
        server.fail(503, "overloaded")
    decision = make_planner(max_retries=2).choose("bed", options)
    assert decision.fallback and len(server.requests) == 3
    # 4xx other than 429 is not retried.
    server.fail(400, "bad request: image too large")
    decision = make_planner().choose("bed", options)
    assert decision.fallback and len(server.requests) == 4
    assert "HTTP 400" in decision.raw["errors"][0]


def test_garbage_response_body_and_refused_connection_fall_back(server, options, make_planner, key_env):
    server.add(Reply(body="<html>proxy error</html>"), Reply(body='{"id": "x", "choices": []}'))
    planner = make_planner(max_retries=0)
    first = planner.choose("bed", options)
    second = planner.choose("bed", options)
    assert first.fallback and second.fallback
    # Nobody listens on the port of a closed server: a connection error, then a fallback.
    dead = http.server.ThreadingHTTPServer(("127.0.0.1", 0), http.server.BaseHTTPRequestHandler)
    port = dead.server_address[1]
    dead.server_close()
    planner = VLMPlanner(
        VLMPlannerConfig(
            vlm=VLMConfig(
                base_url=f"http://127.0.0.1:{port}/v1",
                api_key_env=key_env,
                max_retries=1,
                backoff_base_s=0.01,
                backoff_max_s=0.02,
                timeout_s=1.0,
            )
        )
    )
    decision = planner.choose("bed", options)
    assert decision.fallback and "connection" in decision.reason


def test_key_never_logged_or_recorded(server, options, caplog, make_planner, fake_key):
    caplog.set_level(logging.DEBUG)  # every logger, the SDK's and httpx's included
    # A server that echoes the key in its error (as some proxies do), then a rate limit, then an answer.
    server.fail(401, f"Incorrect API key provided: {fake_key}")
    server.fail(429, f"slow down {fake_key}", headers={"Retry-After": "0"}).reply('{"Reason": "ok", "Choice": 1}')
    planner = make_planner()
    decisions = [planner.choose("bed", options), planner.choose("bed", options)]
    assert decisions[0].fallback and not decisions[1].fallback
    assert "401" in decisions[0].raw["errors"][0]
    assert caplog.records, "expected the run to log something"
    texts = [caplog.text, repr(planner), str(planner.client), repr(planner.client), repr(planner.config), str(planner.config.vlm)]
    texts += [repr(d) for d in decisions] + [json.dumps(d.raw) + json.dumps(d.usage) + d.reason for d in decisions]
    for text in texts:
        assert fake_key not in text
        assert "FAKEKEY-0123" not in text


def test_budget_cap_raises_instead_of_calling(server, options, make_planner):
    server.reply('{"Reason": "x", "Choice": 1}').reply('{"Reason": "x", "Choice": 1}')
    planner = make_planner(max_calls=1)
    assert planner.choose("bed", options).choice == 0
    with pytest.raises(VLMBudgetExceeded, match="max_calls=1"):
        planner.choose("bed", options)
    assert len(server.requests) == 1


def test_cached_decision_costs_no_request(server, options, tmp_path, make_planner):
    server.reply('{"Reason": "x", "Choice": 4}')
    planner = make_planner(cache_dir=str(tmp_path / "cache"))
    first = planner.choose("bed", options)
    second = planner.choose("bed", options)
    assert first.choice == second.choice == 3 and not second.fallback
    assert len(server.requests) == 1
    assert second.usage["cached_calls"] == 1 and second.usage["api_calls"] == 0
    assert planner.client.stats.calls == 1 and planner.client.stats.cached_calls == 1


def test_bad_input_and_single_option(server, options, make_planner):
    planner = make_planner()
    with pytest.raises(PlannerInputError, match="no options"):
        planner.choose("bed", [])
    decision = planner.choose("bed", options[:1])
    assert decision.choice == 0 and not server.requests


def test_free_space_ahead_counts_max_range_as_free_and_ignores_holes():
    intrinsics = Intrinsics.from_hfov(64, 64, 79)
    depth = np.full((64, 64), 5.0, dtype=np.float32)
    view = View(rgb=np.zeros((64, 64, 3), np.uint8), depth=depth, intrinsics=intrinsics, camera_to_world=np.eye(4))
    assert free_space_ahead(view) == pytest.approx(5.0)
    depth[32:48, 21:43] = 1.0  # an obstacle in the band
    assert free_space_ahead(view) == pytest.approx(1.0)
    depth[:] = np.nan
    assert free_space_ahead(view) == 0.0


# -- time bounds and hostile servers ------------------------------------------------------------------


def test_open_circuit_falls_back_at_once_with_the_reason_recorded(server, options, make_planner):
    server.when_exhausted = 503
    planner = make_planner(max_retries=0, circuit_failures=1, circuit_cooldown_s=600.0)
    first = planner.choose("bed", options)
    assert first.fallback and "VLM request failed (server, HTTP 503)" in first.reason
    second = planner.choose("bed", options)
    assert second.fallback and second.reason.startswith("fallback: circuit open; option 4 has the most free space")
    assert second.choice == 3 and "circuit open after 1 failed calls in a row" in second.raw["errors"][0]
    assert second.usage["api_calls"] == 0 and second.usage["attempts"] == 0
    assert len(server.requests) == 1


def test_a_reply_echoing_the_key_leaves_no_trace_of_it_in_the_decision_or_log(server, options, make_planner, fake_key, caplog):
    caplog.set_level(logging.DEBUG)
    server.add(Reply(text='{"Reason": "$api_key", "Choice": 9}', echo_key=True))  # bad: asked again, quoting it
    server.add(Reply(text='{"Reason": "door, $api_key", "Choice": 2}', echo_key=True))
    decision = make_planner().choose("bed", options)
    assert (decision.choice, decision.fallback, decision.reason) == (1, False, "door, ***")
    assert fake_key not in json.dumps(server.requests[1])  # the re-ask quotes the redacted reply
    assert fake_key not in json.dumps(decision.raw) + caplog.text


def _vlm_episode_config(root, server, key_env, max_steps: int, **vlm):
    from imaginenav.compose.config import ComponentSpec, RunConfig, sim_for

    planner = {"base_url": server.url, "model": "test-vlm", "api_key_env": key_env, **vlm}
    return RunConfig(
        dataset_root=str(root),
        split="val",
        sim=sim_for(resolution=(64, 64), max_steps=max_steps),
        proposer=ComponentSpec("uniform"),
        synthesizer=ComponentSpec("oracle"),
        planner=ComponentSpec("vlm", planner),
        detector=ComponentSpec("semantic"),
        controller=ComponentSpec("geometric"),
    )


def _hidden_goal_episode(root) -> str:
    from imaginenav.world.episodes import read_dataset

    hidden = [e for e in read_dataset(root, "val").episodes if not e.info.get("goal_visible_from_start", True)]
    assert hidden, "the fixture dataset has no episode whose goal is out of sight at the start"
    return str(hidden[0].episode_id)


@pytest.mark.gl
def test_an_episode_against_a_hanging_server_falls_back_every_time_and_stops_calling(builtin_dataset, server, key_env):
    """60 steps against a server that never answers: each call ends at its 0.5 s deadline (not after
    3 x 30 s of read timeouts), the circuit opens after 3 failures, every later decision falls back
    at once ("circuit open"): about 1.5 s of waiting in all, where the defaults before cost minutes
    a decision."""
    from imaginenav.compose.episode import run_episode

    server.when_exhausted = HANG
    config = _vlm_episode_config(
        builtin_dataset,
        server,
        key_env,
        60,
        timeout_s=30.0,
        max_retries=2,
        call_deadline_s=0.5,
        circuit_failures=3,
        circuit_cooldown_s=3600.0,
    )
    run = run_episode(config, episode_id=_hidden_goal_episode(builtin_dataset), record_images=False)
    try:
        decisions = [c.decision for c in run.agent.history if c.decision.get("choice") is not None]
        asked = [d for d in decisions if d["reason"] != "only one option"]
        assert len(asked) >= 4, f"too few planning cycles to see the circuit open: {[d['reason'] for d in decisions]}"
        assert all(d["fallback"] for d in asked)
        assert all("VLM request failed (timeout)" in d["reason"] for d in asked[:3])
        assert all(d["reason"].startswith("fallback: circuit open;") for d in asked[3:])
        assert len(server.requests) == 3  # one attempt per failed call: no time was left to retry
        assert sum(d["usage"]["api_calls"] for d in asked) == 3
        assert run.metrics["num_steps"] <= 60
    finally:
        run.close()


@pytest.mark.gl
def test_a_server_echoing_the_key_gets_it_into_no_run_file_nor_the_log(
    builtin_dataset, server, key_env, fake_key, tmp_path, caplog
):
    from imaginenav.compose.episode import run_episode_to_folder

    caplog.set_level(logging.DEBUG)
    server.when_exhausted = Reply(text='{"Reason": "key $api_key looks good", "Choice": 1}', echo_key=True)
    config = _vlm_episode_config(builtin_dataset, server, key_env, 40)
    done = run_episode_to_folder(config, episode_id=_hidden_goal_episode(builtin_dataset), out_dir=tmp_path / "run")
    assert server.requests, "the planner never asked the server"
    events = (done.folder / "events.jsonl").read_text()
    assert "key *** looks good" in events  # the reason was kept, redacted
    for path in done.folder.rglob("*"):
        if path.is_file() and path.suffix in (".jsonl", ".json", ".html", ".txt"):
            assert fake_key not in path.read_text(), path
    assert fake_key not in caplog.text


def test_the_place_memory_adds_one_line_per_option_and_nothing_without_it(server, options, make_planner):
    """With memory='keyframes' each option's line says whether it leads back to explored space; the
    exact prompt, sent to the scripted server, is the paper's otherwise (the memory-free prompt is unchanged)."""
    from dataclasses import replace

    from imaginenav.agents.memory import OptionMemory

    planner = make_planner()
    plain = planner.build_prompt("bed", options[:2])
    remembered = [replace(options[0], memory=OptionMemory(True, 42)), replace(options[1], memory=OptionMemory(False, None))]
    server.reply('{"Reason": "new space", "Choice": 2}')
    decision = planner.choose("bed", remembered)
    assert decision.choice == 1
    (prompt,) = message_texts(server.received[0].body)
    assert prompt == plain.replace(
        "Option 1\nOption 2\n",
        "Option 1: leads back to explored space (visited 42 steps ago)\nOption 2: leads to space not visited yet\n",
    )
    assert "Option 1\nOption 2\n" in plain


def test_memory_thumbnails_send_a_second_image_of_the_places_options_lead_back_to(server, options, make_planner):
    from dataclasses import replace

    from imaginenav.agents.memory import OptionMemory
    from imaginenav.vlm.stitch import stitch_options

    thumb = np.full((32, 32, 3), 200, np.uint8)
    remembered = [
        replace(options[0], memory=OptionMemory(False, None)),
        replace(options[1], memory=OptionMemory(True, 30, thumb)),
        replace(options[2], memory=OptionMemory(True, 8, thumb // 2)),
    ]
    server.reply('{"Reason": "new", "Choice": 1}').reply('{"Reason": "new", "Choice": 1}')
    make_planner({"memory_thumbnails": True}).choose("bed", remembered)
    body = server.received[0].body
    (prompt,) = message_texts(body)
    assert "A second image shows what you saw before at the places that options 2, 3 lead back to." in prompt
    first, second = image_urls(body)
    sent = np.asarray(decode_data_url(second).convert("RGB"))
    assert np.array_equal(sent, stitch_options([thumb, thumb // 2], ["2", "3"], columns=2))
    make_planner().choose("bed", remembered)  # off by default: one image, no sentence
    assert len(image_urls(server.received[1].body)) == 1 and "second image" not in message_texts(server.received[1].body)[0]
