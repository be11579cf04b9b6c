"""The record of what was changed while a run went: who asked, old and new, in step order."""
from hydro_bringup.changes import LIVE_VIEW, SCHEDULED, SERVICE, attribute, lines, relabel_swap

CTL = "/nec_controller"


def test_service_writes_scheduled_swaps_and_live_view_writes_are_told_apart():
    events = [  # what /parameter_events announced (step: the loop's when it came)
        {"step": 1200, "node": CTL, "name": "controller_bandwidth", "new": 7.5},
        {"step": 3000, "node": CTL, "name": "active_observer", "new": "nec_observer"},
        {"step": 4100, "node": "/nec_observer", "name": "observer_bandwidth", "new": 40.0},
        {"step": 4200, "node": "/plant", "name": "use_sim_time", "new": True},     # not asked
    ]
    claims = [{"node": CTL, "name": "active_observer", "old": "bilinear_observer",
               "new": "nec_observer"}]                      # the live view made that write
    changes = attribute(events, claims, scheduled=[(2000, "bilinear_observer")],
                        initial={(CTL, "controller_bandwidth"): 6.0}, observer="nec_observer")
    got = [(c.step, c.node, c.name, c.old, c.new, c.by) for c in changes]
    assert got == [
        (1200, CTL, "controller_bandwidth", 6.0, 7.5, SERVICE),
        (2000, CTL, "active_observer", "nec_observer", "bilinear_observer", SCHEDULED),
        (3000, CTL, "active_observer", "bilinear_observer", "nec_observer", LIVE_VIEW),
        (4100, "/nec_observer", "observer_bandwidth", None, 40.0, SERVICE)]   # old not known
    printed = lines(changes, 1e-3)
    assert printed[0] == ("  step 1200 (t = 1.200 s): /nec_controller.controller_bandwidth "
                          "6 -> 7.5 (service)")
    assert printed[3].endswith("observer_bandwidth ? -> 40 (service)")
    # the controller calls every planned swap scheduled; the record says who asked
    assert relabel_swap("step 3000 (t = 3.000 s): bilinear_observer -> nec_observer (scheduled "
                        "swap)", changes).endswith("(swap asked by live view)")
    assert relabel_swap("step 2000 (t = 2.000 s): nec_observer -> bilinear_observer (scheduled "
                        "swap)", changes).endswith("(scheduled swap)")


def test_a_scheduled_swap_to_the_active_observer_is_no_change():
    assert attribute([], [], scheduled=[(500, "nec_observer")], initial={},
                     observer="nec_observer") == []
