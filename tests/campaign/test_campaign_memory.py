"""A long campaign's memory: the writing process does not grow with the scenarios committed."""

import os

from maglevsim.campaign import campaign_from_text, run_campaign
from maglevsim.campaign.store import FILE_SPACE, METADATA_CACHE, CampaignStore

BASE = """
[run]
duration = "10 ms"
sample_rate = "1 kHz"
speed = "20 m/s"

[noise]
gap = "1 um"
current = "5 mA"
acceleration = "0.01 m/s^2"
seed = 1
"""

CAMPAIGN = """
[campaign]
base = "base.toml"
scenarios = {n}
seed = 1

[vary]
"run.speed" = {{ uniform = ["5 m/s", "30 m/s"] }}
"""

#: What a commit may leave behind in the writing process [bytes]. A commit is to keep nothing of its
#: scenario: the index of statuses is made whole at opening, the HDF5 metadata cache has a fixed size
#: (METADATA_CACHE), the progress record is rewritten in place, and freed file space is not tracked
#: (FILE_SPACE: HDF5's default strategy keeps a record of every freed block, about 4 kB a commit).
#: 2 kB a commit is 200 MB over a campaign of 100,000, which with the process's start (about 250 MB)
#: stays within its budget of 500 MB; keeping one scenario's tables (11 samples of 24 columns, 2 kB)
#: and their HDF5 objects, the group headers of the dataset in the cache, or the records of freed
#: space exceeds it. The growth is measured from commit FROM (the cache filled, the process's heap
#: grown to its working size, within the first 100 commits) to commit N: over 500 commits, 2 kB a
#: commit is 1 MB, 250 of the process's 4 kB pages.
GROWTH_PER_COMMIT = 2_000
FROM, N = 200, 700


def _rss() -> int:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


def test_resident_memory_is_flat_in_the_scenarios_committed(tmp_path):
    n = N
    (tmp_path / "base.toml").write_text(BASE)
    campaign = campaign_from_text(CAMPAIGN.format(n=n), base_dir=tmp_path)
    marks = {}

    def progress(done, total, failed):
        if done in (FROM, total):
            marks[done] = _rss()

    summary = run_campaign(campaign, tmp_path / "c.h5", workers=1, progress=progress)
    assert summary.ok == n
    growth = (marks[n] - marks[FROM]) / (n - FROM)
    assert growth < GROWTH_PER_COMMIT, f"{growth / 1e3:.1f} kB per commit"


def test_the_dataset_open_for_a_run_has_a_metadata_cache_of_fixed_size(tmp_path):
    (tmp_path / "base.toml").write_text(BASE)
    campaign = campaign_from_text(CAMPAIGN.format(n=3000), base_dir=tmp_path)
    with CampaignStore(tmp_path / "c.h5", campaign) as store:      # every group read at opening
        config = store.file.id.get_mdc_config()
        assert config.max_size == config.min_size == METADATA_CACHE and config.incr_mode == 0
        assert store.file.id.get_mdc_size()[2] <= METADATA_CACHE


def test_the_dataset_tracks_no_freed_space(tmp_path):
    import h5py

    (tmp_path / "base.toml").write_text(BASE)
    campaign = campaign_from_text(CAMPAIGN.format(n=3), base_dir=tmp_path)
    run_campaign(campaign, tmp_path / "c.h5", workers=1)
    with h5py.File(tmp_path / "c.h5", "r") as f:
        strategy, persist, threshold = f.id.get_create_plist().get_file_space_strategy()
    assert FILE_SPACE == "none" and strategy == h5py.h5f.FSPACE_STRATEGY_NONE and not persist
