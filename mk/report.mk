# Design review report: `make report` writes build/report/index.html (one self-contained page, figures inline
# as SVG) and the figures as PNG beside it, for the design the SIL flies. It reads what the other targets left:
# build/sil (make sil, make sil-faults), build/campaign (make campaign), build/verify (make verify); a folder
# that is not there is stated on the page. The flight code described is the SIL's (build/sil/gen/<numeric>),
# else it is generated into build/report/gen/<numeric>. REPORT_ARGS passes options through (e.g. --gen DIR).
REPORT_OUT ?= build/report
REPORT_ARGS ?=

.PHONY: report

report: venv
	$(CRMGEN) report $(SIL_DESIGN) -o $(REPORT_OUT) --sil $(SIL_OUT) --campaign build/campaign \
	    --verify build/verify $(REPORT_ARGS)
