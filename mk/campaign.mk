# Monte Carlo campaigns: `make campaign` flies the committed example (campaigns/ghv_roll45.toml:
# 400 dispersed cases of the paper's 45 deg roll command, baseline beside adaptive) on all local cores and
# writes build/campaign/ghv_roll45/{results.csv,summary.md,summary.json,map_*.png}. Interrupted, it resumes.
# CAMPAIGN_ARGS passes options through, e.g. CAMPAIGN_ARGS="--scheduler tcp://127.0.0.1:8786 --cases 2000".
CAMPAIGN ?= campaigns/ghv_roll45.toml
CAMPAIGN_ARGS ?=

.PHONY: campaign

campaign: setup-sil
	$(CRMGEN) campaign $(CAMPAIGN) $(CAMPAIGN_ARGS)
