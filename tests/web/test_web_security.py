"""The page's guards as units: what a bound address means, which Host headers a policy answers
to, the redaction of paths in answers, and the page's own default skill (the end-to-end attacks
are in test_attacks_web.py)."""

import socket

import pytest

from teachable.skill import Skill
from teachable.web.defaults import default_skill, default_skill_config
from teachable.web.errors import redact_paths
from teachable.web.security import HostPolicy, resolve_binding


@pytest.mark.parametrize("host, address, loopback, wildcard", [
    ("127.0.0.1", "127.0.0.1", True, False),
    ("127.1", "127.0.0.1", True, False),          # inet_aton: the spelling of 127.0.0.1
    ("127.0.0.2", "127.0.0.2", True, False),
    ("2130706433", "127.0.0.1", True, False),     # the same address as one number
    ("0.0.0.0", "0.0.0.0", False, True),
    ("localhost", None, True, False),
])
def test_a_binding_is_what_the_address_means(host, address, loopback, wildcard):
    binding = resolve_binding(host)
    assert address is None or str(binding.address) == address
    assert (binding.loopback, binding.wildcard) == (loopback, wildcard)


def test_an_ipv6_binding_prints_a_url_in_brackets():
    if not socket.has_ipv6:
        pytest.skip("no IPv6 here")
    binding = resolve_binding("::1")
    assert binding.loopback and binding.url(8000) == "http://[::1]:8000/"
    assert resolve_binding("::").wildcard


def test_a_host_that_resolves_nowhere_is_refused_naming_the_flag():
    with pytest.raises(ValueError, match="--host: expected an address or a host name"):
        resolve_binding("no-such-host.invalid")


@pytest.mark.parametrize("header, allowed", [
    ("127.0.0.1:8000", True), ("127.0.0.7", True), ("[::1]:8000", True), ("localhost:80", True),
    ("LOCALHOST", True), ("localhost.", True),
    ("evil.example", False), ("127.0.0.1.evil.example", False), ("localhost.evil.example", False),
    ("192.168.1.20:8000", False), ("[::ffff:8.8.8.8]", False), ("", False),
])
def test_a_loopback_policy_answers_to_loopback_hosts_only(header, allowed):
    assert HostPolicy.for_binding(resolve_binding("127.1")).allows(header) is allowed


def test_an_all_interfaces_policy_takes_addresses_and_own_names_but_no_other_name():
    policy = HostPolicy.for_binding(resolve_binding("0.0.0.0"))
    assert policy.allows("192.168.1.20:8000") and policy.allows("127.0.0.1")
    assert policy.allows(socket.gethostname()) and policy.allows("localhost")
    assert not policy.allows("evil.example") and not policy.allows("evil.example:8000")


def test_a_policy_of_names_takes_those_names_only():
    policy = HostPolicy(["127.0.0.1", "localhost"])
    assert policy.allows("127.0.0.1:8000") and policy.allows("localhost")
    assert not policy.allows("127.0.0.2") and not policy.allows("rebound.example")
    with pytest.raises(ValueError, match="addresses 'loopback', 'any' or 'none'"):
        HostPolicy([], "some")


@pytest.mark.parametrize("text, expected", [
    ("/tmp/pytest-7/run/page.db is locked", "page.db is locked"),
    ("no item 3 in /srv/data/teach.db", "no item 3 in teach.db"),
    ("cannot read '/home/me/s.db': denied", "cannot read 's.db': denied"),
    ("C:\\Users\\me\\s.db is damaged", "s.db is damaged"),
    ("x / y and 1/2 and a/b.db stay", "x / y and 1/2 and a/b.db stay"),
])
def test_answers_name_files_without_their_folders(text, expected):
    assert redact_paths(text) == expected


def test_the_page_teaches_the_skill_of_the_thesis_drawing_experiments():
    skill = Skill.from_config(default_skill_config())
    reference = default_skill()
    assert (skill.n_basis, skill.n_steps, skill.n_dims) == (5, 50, 2)
    assert skill.promp_noise == 1e-4 and skill.get_config() == reference.get_config()
    config = default_skill_config()
    assert (config["ridge"], config["noise"], config["prior_mean"]) == (1e-4, 2.5e-3, "zero")
    assert config["kernel"]["params"]["k2"]["params"]["length_scale"] == 4.0
