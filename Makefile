# cdyn: every target creates its own virtual environment; nothing is assumed installed.
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
CDYN   := $(VENV)/bin/cdyn
MAIN_SPEC ?= specs/paper/ex01_nonautonomous_parabola.yaml

.PHONY: install run test test-all lint bench figures clean-outputs

install: $(VENV)/.installed

$(VENV)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[dev]'
	touch $@

## run: the main job on a shipped spec (Example 1 of the paper)
run: install
	$(CDYN) run $(MAIN_SPEC)

## test: the default suite (excludes tests marked slow)
test: install
	$(PY) -m pytest -q -m "not slow"

## test-all: everything, slow tests included
test-all: install
	$(PY) -m pytest -q

lint: install
	$(VENV)/bin/ruff check engine cli tests

## bench: cdyn against the hand-written baseline (tests/benchmarks/; BENCH_ARGS="--strict" fails on a missed target)
bench: install
	$(PY) tests/benchmarks/bench.py $(BENCH_ARGS)

## figures: the paper's Figs. 1-11 as PNGs under outputs/figures/ with index.md.
## Real dependencies: spec -> data/*.h5 (cdyn run) and data/*.json (cdyn equilibria) ->
## figNN*.png (cdyn plot; also re-drawn when the figure code changes) -> index.md.
## `make -j2 figures` runs independent jobs in parallel; an unchanged tree does nothing.
FIGDIR      ?= outputs/figures
FIGDATA      = $(FIGDIR)/data
FIG_T1      ?=
FIG1_WINDOW ?= 1970:1990
FIG_T1_ARG   = $(if $(FIG_T1),--t-end $(FIG_T1))
FIGMOD       = engine/figures/paper
FIGCOMMON    = engine/figures/__init__.py engine/figures/_common.py
S_EX01       = specs/figures/fig02_ex01_recovered.yaml
S_EX01R      = specs/figures/fig01_ex01_reduced_eq24.yaml
S_EX04A      = specs/paper/ex04a_free_particle_nonholonomic.yaml
S_EX08A      = specs/paper/ex08a_parabola_autonomous.yaml
S_EX08B      = specs/paper/ex08b_paraboloid_ring.yaml
S_EX08B_S    = specs/figures/fig05_ex08b_plane_stable_ring.yaml
S_EX08B_U    = specs/figures/fig08_ex08b_plane_unstable_ring.yaml
S_EX11       = specs/paper/ex11_nonholonomic.yaml
S_EX12       = specs/paper/ex12_nine_lines.yaml
S_EX12U      = specs/figures/fig11_ex12_unconstrained.yaml
FIG_PNGS    :=

# Each job's command line is kept in $(FIGDATA)/NAME.cmd, rewritten (while the Makefile is
# read, and only for figure goals) just when it changes; jobs depend on it, so editing a
# job's --set/--t-end/--option below re-runs that job alone.
fig_active := $(filter figures $(FIGDIR)/%,$(MAKECMDGOALS))
fig_same = $(and $(findstring $(1),$(2)),$(findstring $(2),$(1)))
fig_keep = $(if $(fig_active),$(shell mkdir -p $(FIGDATA))$(if $(call fig_same,$(strip \
  $(file < $(FIGDATA)/$(1).cmd)),$(strip $(2))),,$(file > $(FIGDATA)/$(1).cmd,$(strip $(2)))))
# fig_run NAME,SPEC,ARGS: $(FIGDATA)/NAME.h5 from `cdyn run SPEC ARGS`
define fig_run
$(call fig_keep,$(1),cdyn run $(2) $(3))
$(FIGDATA)/$(1).h5: $(2) $(FIGDATA)/$(1).cmd | $(VENV)/.installed
	$(CDYN) run $(2) -o $$@ --quiet $(3)
endef
# fig_eq NAME,SPEC,ARGS: $(FIGDATA)/NAME.json from `cdyn equilibria SPEC --json -o`
define fig_eq
$(call fig_keep,$(1),cdyn equilibria $(2) $(3))
$(FIGDATA)/$(1).json: $(2) $(FIGDATA)/$(1).cmd | $(VENV)/.installed
	$(CDYN) equilibria $(2) --json -o $$@ $(3) > /dev/null
endef
# fig_png FILE,PLOT,MODULES,INPUTS,OPTIONS: $(FIGDIR)/FILE.png from `cdyn plot PLOT INPUTS`
# (MODULES: the figure's modules under $(FIGMOD), the paper's figures, without .py,
# separated by spaces)
define fig_png
$(call fig_keep,$(1),cdyn plot $(2) $(4) $(5))
$(FIGDIR)/$(1).png: $(4) $(FIGDATA)/$(1).cmd $(FIGCOMMON) $(foreach m,$(3),$(FIGMOD)/$(m).py) | $(VENV)/.installed
	$(CDYN) plot $(2) $(4) -o $$@ $(5)
FIG_PNGS += $(FIGDIR)/$(1).png
endef
d = $(addprefix $(FIGDATA)/,$(1))

# Figs. 1-2, Example 1 (the long runs; FIG_T1 shortens them)
$(eval $(call fig_run,fig01_reduced,$(S_EX01R),$(FIG_T1_ARG)))
$(eval $(call fig_run,fig02_reduced_tight,$(S_EX01R),--rtol 3e-14 --atol 1e-16 $(FIG_T1_ARG)))
$(eval $(call fig_run,fig02_standard,$(S_EX01),--formulation standard $(FIG_T1_ARG)))
$(eval $(call fig_run,fig02_constraint_velocity,$(S_EX01),--formulation constraint-velocity $(FIG_T1_ARG)))
F2 = $(call d,fig02_reduced_tight.h5 fig01_reduced.h5)
$(eval $(call fig_png,fig01a_q2_time_history,fig01a,ex01,$(call d,fig01_reduced.h5),--option window=$(FIG1_WINDOW)))
$(eval $(call fig_png,fig01b_phase_portrait,fig01b,ex01,$(call d,fig01_reduced.h5)))
$(eval $(call fig_png,fig02a_x1_error_standard,fig02a,ex01,$(F2) $(call d,fig02_standard.h5)))
$(eval $(call fig_png,fig02b_standard_residual,fig02b,ex01,$(call d,fig02_standard.h5)))
$(eval $(call fig_png,fig02c_constraint_velocity_residual,fig02c,ex01,$(call d,fig02_constraint_velocity.h5 fig02_standard.h5)))
$(eval $(call fig_png,fig02d_x1_error_recovered,fig02d,ex01,$(F2) $(call d,fig02_constraint_velocity.h5 fig02_standard.h5)))

# Fig. 3, Example 4A: two orbits through the origin and the two trivial ones
$(eval $(call fig_run,fig03_orbit_p1_r1,$(S_EX04A),--set p=1 --set r=1 --t-end 6))
$(eval $(call fig_run,fig03_orbit_p1_rm1,$(S_EX04A),--set p=1 --set r=-1 --t-end 6))
$(eval $(call fig_run,fig03_trivial_p0,$(S_EX04A),--set c=-6 --set p=0 --set r=1 --t-end 12))
$(eval $(call fig_run,fig03_trivial_r0,$(S_EX04A),--set a=-5 --set p=1 --set r=0 --t-end 10))
$(eval $(call fig_png,fig03_twisted_surface,fig03,ex04,$(call d,fig03_orbit_p1_r1.h5 fig03_orbit_p1_rm1.h5 fig03_trivial_p0.h5 fig03_trivial_r0.h5)))

# Fig. 4, Example 8A: (a) k1 = -1, k2 = 1 and (b) k1 = 1, k2 = -1; runs "c2 c4 t_end"
F4A_K = --set k1=-1 --set k2=1
F4B_K = --set k1=1 --set k2=-1
F4A_RUNS = in1:0.4:0:20 in2:0.8:0:20 in3:1.2:0:20 \
  het_up:-sqrt(2)+1e-6:sqrt(2/3)*1e-6:38 het_dn:sqrt(2)-1e-6:-sqrt(2/3)*1e-6:38 \
  sep_r_in:2.5:-(2.5**2/2-1)/sqrt(1+2.5**2):12 sep_l_in:-2.5:(2.5**2/2-1)/sqrt(1+2.5**2):12 \
  sep_r_out:sqrt(2)+1e-6:sqrt(2/3)*1e-6:25 sep_l_out:-sqrt(2)-1e-6:-sqrt(2/3)*1e-6:25 \
  out1:0:1.3:10 out2:0:-1.3:10 out3:2:-1.2:10 out4:-2:1.2:10
F4B_RUNS = hom_r:1e-6:1e-6:32 hom_l:-1e-6:-1e-6:32 in1:1.6:0:20 in2:1.9:0:20 \
  in3:-1.6:0:20 in4:-1.9:0:20 out1:2.2:0:20 out2:2.5:0:20 out3:0:0.6:20
f4arg = --set 'c2=$(word 2,$(subst :, ,$(1)))' --set 'c4=$(word 3,$(subst :, ,$(1)))' --t-end $(word 4,$(subst :, ,$(1)))
f4name = $(word 1,$(subst :, ,$(1)))
$(foreach r,$(F4A_RUNS),$(eval $(call fig_run,fig04a_$(call f4name,$(r)),$(S_EX08A),$(F4A_K) $(call f4arg,$(r)))))
$(foreach r,$(F4B_RUNS),$(eval $(call fig_run,fig04b_$(call f4name,$(r)),$(S_EX08A),$(F4B_K) $(call f4arg,$(r)))))
$(eval $(call fig_eq,fig04a_equilibria,$(S_EX08A),$(F4A_K)))
$(eval $(call fig_eq,fig04b_equilibria,$(S_EX08A),$(F4B_K)))
$(eval $(call fig_png,fig04a_phase_portrait_k1m1_k2p1,fig04,ex08a,$(call d,fig04a_equilibria.json $(foreach r,$(F4A_RUNS),fig04a_$(call f4name,$(r)).h5))))
$(eval $(call fig_png,fig04b_phase_portrait_k1p1_k2m1,fig04,ex08a,$(call d,fig04b_equilibria.json $(foreach r,$(F4B_RUNS),fig04b_$(call f4name,$(r)).h5))))

# Figs. 5-9, Example 8B; plane runs "s0 v0 t_end theta0" (s0 = rho + x(0), v0 = x_dot(0))
F5_RUNS = hom_r:1e-6:2e-6:18:pi/6 hom_l:-1e-6:-2e-6:18:pi/6 in_r1:2.3:0:16:pi/6 \
  in_r2:2.6:0:16:pi/6 in_l1:-2.3:0:16:pi/6 in_l2:-2.6:0:16:pi/6 out1:3:0:16:pi/6 \
  out2:3.3:0:16:pi/6 out3:0:0.6:16:pi/6
F6_RUNS = hom_t0:1e-6:2e-6:16:0 hom_t45:1e-6:2e-6:16:pi/4 hom_t90:1e-6:2e-6:16:pi/2 \
  hom_t0n:-1e-6:-2e-6:16:0 hom_t45n:-1e-6:-2e-6:16:pi/4 hom_t90n:-1e-6:-2e-6:16:pi/2
F8_RUNS = het_lo:2-1e-6:-2*sqrt(2/5)*1e-6:24:pi/6 het_up:-2+1e-6:2*sqrt(2/5)*1e-6:24:pi/6 \
  per1:1:0:16:pi/6 per2:0:1.2:16:pi/6 enter_r:3:-sqrt(1.25):10:pi/6 \
  enter_l:-3:sqrt(1.25):10:pi/6 leave_r:2+1e-6:2*sqrt(2/5)*1e-6:14:pi/6 \
  leave_l:-2-1e-6:-2*sqrt(2/5)*1e-6:14:pi/6 open:0:3:6:pi/6 open2:0:-3:6:pi/6
F9_RUNS = het_lo2:2-1e-6:-2*sqrt(2/5)*1e-6:24:3*pi/4 het_up2:-2+1e-6:2*sqrt(2/5)*1e-6:24:3*pi/4 \
  per2:1:0:16:3*pi/4
f5arg = --set 's0=$(word 2,$(subst :, ,$(1)))' --set 'v0=$(word 3,$(subst :, ,$(1)))' --t-end $(word 4,$(subst :, ,$(1))) --set 'theta0=$(word 5,$(subst :, ,$(1)))'
$(foreach r,$(F5_RUNS),$(eval $(call fig_run,fig05_$(call f4name,$(r)),$(S_EX08B_S),$(call f5arg,$(r)))))
$(foreach r,$(F6_RUNS),$(eval $(call fig_run,fig06_$(call f4name,$(r)),$(S_EX08B_S),$(call f5arg,$(r)))))
$(foreach r,$(F8_RUNS),$(eval $(call fig_run,fig08_$(call f4name,$(r)),$(S_EX08B_U),$(call f5arg,$(r)))))
$(foreach r,$(F9_RUNS),$(eval $(call fig_run,fig09_$(call f4name,$(r)),$(S_EX08B_U),$(call f5arg,$(r)))))
$(eval $(call fig_run,fig06_near_ring,$(S_EX08B),))
$(eval $(call fig_run,fig07_spiral,$(S_EX08B),--set eps2=0.02))
$(eval $(call fig_eq,fig05_equilibria,$(S_EX08B_S),))
$(eval $(call fig_eq,fig08_equilibria,$(S_EX08B_U),))
F6_DATA = fig05_equilibria.json fig06_near_ring.h5 $(foreach r,$(F6_RUNS),fig06_$(call f4name,$(r)).h5)
$(eval $(call fig_png,fig05_homoclinic_orbits,fig05,ex08b,$(call d,fig05_equilibria.json $(foreach r,$(F5_RUNS),fig05_$(call f4name,$(r)).h5))))
$(eval $(call fig_png,fig06_orbits_near_ring_and_origin,fig06,ex08b_views ex08b,$(call d,$(F6_DATA))))
$(eval $(call fig_png,fig07_spiral_orbit,fig07,ex08b_views ex08b,$(call d,fig05_equilibria.json fig07_spiral.h5 fig06_near_ring.h5)))
$(eval $(call fig_png,fig08_heteroclinic_orbits,fig08,ex08b,$(call d,fig08_equilibria.json $(foreach r,$(F8_RUNS),fig08_$(call f4name,$(r)).h5))))
$(eval $(call fig_png,fig09_heteroclinic_structure,fig09,ex08b_views ex08b,$(call d,fig08_equilibria.json fig08_per1.h5 fig09_per2.h5 fig08_het_lo.h5 fig08_het_up.h5 fig09_het_lo2.h5 fig09_het_up2.h5 fig08_open.h5)))

# Figs. 10-11, Examples 11 and 12 (equilibria only)
$(eval $(call fig_eq,fig10_ex11_equilibria,$(S_EX11),))
$(eval $(call fig_eq,fig11_ex12_equilibria,$(S_EX12),))
$(eval $(call fig_eq,fig11_ex12_unconstrained_equilibria,$(S_EX12U),))
$(eval $(call fig_png,fig10_ex11_equilibrium_stability,fig10,equilibrium_maps,$(call d,fig10_ex11_equilibria.json)))
$(eval $(call fig_png,fig11_ex12_nine_lines,fig11,equilibrium_maps,$(call d,fig11_ex12_equilibria.json fig11_ex12_unconstrained_equilibria.json)))

$(call fig_keep,index,cdyn plot index $(FIG_PNGS))
$(FIGDIR)/index.md: $(FIG_PNGS) $(FIGDATA)/index.cmd $(FIGMOD)/index.py $(FIGCOMMON) \
  | $(VENV)/.installed
	$(CDYN) plot index $(FIG_PNGS) -o $@ $(if $(FIG_T1),--option 'title=Quick batch \
	  (make figures-quick): Figs. 1-2 stop at t = $(FIG_T1) s; the paper integrates to 2000 s.')

figures: install $(FIGDATA)/fig02_constraint_velocity.h5 $(FIGDIR)/index.md

## figures-quick: the same batch with Figs. 1-2 to t = 200 s, under outputs/figures/quick/ (CI)
.PHONY: figures-quick
figures-quick:
	$(MAKE) figures FIGDIR=outputs/figures/quick FIG_T1=200 FIG1_WINDOW=180:200

# a failed cdyn command leaves no stale output behind for the next make
.DELETE_ON_ERROR:

clean-outputs:
	rm -rf outputs/*.h5 outputs/*.json outputs/figures
