"""A calibration's evaluations on a real Dask cluster (worker processes on loopback, as `dask worker`
gives `--scheduler tcp://HOST:PORT`) are the drillstring rig's co-simulations, the same as in this
process: statistics equal to the last bit, whichever worker ran each, and in order."""

import os

import pandas as pd
import pytest

from orchestrator.calibration.evaluation import Evaluator
from orchestrator.calibration.rig import rig_model, rig_parameters
from orchestrator.experiments.scenarios import get_scenario
from orchestrator.system.spec import builtin_system

#: Seeds of this module's evaluations, used by no other test.
SEEDS = (918_001, 918_002, 918_003, 918_004)


@pytest.mark.slow  # two worker processes that each build the rig's master: 207 s on a loaded machine (load 12)
def test_rig_evaluations_on_a_loopback_dask_cluster_equal_the_local_ones():
    distributed = pytest.importorskip("distributed")
    import logging

    scenario = get_scenario("BB-M")
    parameters, _ = rig_parameters(scenario, ["drillstring.bit_mu_c", "drillstring.wob"])
    model = rig_model(builtin_system(), scenario, parameters, 7.5)
    thetas = [{"drillstring.bit_mu_c": mu, "drillstring.wob": wob} for mu, wob in
              ((0.30, 30.0), (0.36, 30.0), (0.30, 33.0), (0.30, 30.0))]
    local = Evaluator(model, workers=1)(thetas, SEEDS)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None, silence_logs=logging.ERROR) as cluster:
        assert cluster.scheduler_address.startswith("tcp://127.0.0.1:")
        with Evaluator(model, scheduler=cluster.scheduler_address) as ev:
            remote = ev(thetas, SEEDS)
            workers = ev._client.run(os.getpid)
    assert len(set(workers.values()) - {os.getpid()}) == 2  # two worker processes of their own
    pd.testing.assert_frame_equal(local, remote, check_exact=True)
    # each row is the run asked for: bit friction, weight on bit and the seed (the chaos) each move them
    assert not local.iloc[0].equals(local.iloc[1]) and not local.iloc[0].equals(local.iloc[2])
    assert not local.iloc[0].equals(local.iloc[3])
