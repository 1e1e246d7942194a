import threading

from robot_io.streams import Hub, LatestQueue


def test_latest_queue_drops_oldest():
    q: LatestQueue[int] = LatestQueue(maxsize=3)
    for i in range(10):
        q.put(i)
    assert len(q) == 3
    assert q.dropped == 7
    assert [q.get(0), q.get(0), q.get(0)] == [7, 8, 9]
    assert q.get(timeout_s=0.01) is None


def test_get_latest_discards_backlog():
    q: LatestQueue[int] = LatestQueue(maxsize=5)
    for i in range(4):
        q.put(i)
    assert q.get_latest(0) == 3
    assert len(q) == 0


def test_close_wakes_a_waiting_consumer():
    q: LatestQueue[int] = LatestQueue()
    got = []
    t = threading.Thread(target=lambda: got.append(q.get(timeout_s=5)))
    t.start()
    q.close()
    t.join(timeout=1)
    assert not t.is_alive() and got == [None]


def test_hub_filters_and_fans_out():
    hub: Hub[object] = Hub()
    ints = hub.subscribe(accept=lambda x: isinstance(x, int))
    everything = hub.subscribe(maxsize=10)
    for item in (1, "a", 2):
        hub.publish(item)
    assert [ints.get(0), ints.get(0)] == [1, 2]
    assert [everything.get(0) for _ in range(3)] == [1, "a", 2]
    hub.unsubscribe(ints)
    hub.publish(3)
    assert ints.get(0) is None
