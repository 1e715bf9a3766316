"""The multi-node path: exploration on a local Ray cluster of two simulated nodes (one CPU each,
so each worker runs on its own node) gives the buffer that a one-node runtime gives."""

import pytest
import torch

ray = pytest.importorskip("ray", reason="the ray extra: pip install 'torchsym[ray]'")

from ray.cluster_utils import Cluster  # noqa: E402

from torchsym.envs import collect  # noqa: E402
from torchsym.envs.ray_backend import ray_runtime  # noqa: E402

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")


def test_two_simulated_nodes_give_the_buffer_of_one():
    if ray.is_initialized():
        ray.shutdown()
    cluster = Cluster(initialize_head=True,
                      head_node_args={"num_cpus": 1, "_system_config": {"worker_niceness": 0}})
    try:
        cluster.add_node(num_cpus=1)
        cluster.wait_for_nodes()
        seed = int(torch.randint(1000, (1,)))
        spread = collect("Reacher-v5", 400, seed=seed, backend="ray", num_workers=2, address=cluster.address,
                         progress=False)
        assert len([n for n in ray.nodes() if n["Alive"]]) == 2
    finally:
        ray.shutdown()
        cluster.shutdown()
    try:
        ray_runtime(num_cpus=2)
        one = collect("Reacher-v5", 400, seed=seed, backend="ray", num_workers=2, progress=False)
    finally:
        ray.shutdown()
    assert torch.equal(spread, one), seed
