# mfm_locate end to end on a small simulated scenario: --mode pdr and the matching modes on the
# scenario's true-field map; exit codes 0 / 1 / 2, no partial output on bad input, the trajectory
# file is what mfm_eval reads.
include(${CMAKE_CURRENT_LIST_DIR}/cli_common.cmake)
macro(run expect_code)
  expect_exit(${expect_code} ${ARGN})
endmacro()
set(ERROR_TOOL mfm_locate)
file(REMOVE_RECURSE ${WORK})
run(0 ${SIM} scenario --out ${WORK}/scen --no-survey --phones pixel2 --tests-per-phone 1)
set(rec ${WORK}/scen/tests/pixel2_walk1)
run(0 ${LOCATE} --help)
run(2 ${LOCATE})
run(2 ${LOCATE} ${rec} --out ${WORK}/t.csv --mode teleport)
run(2 ${LOCATE} ${rec} --out ${WORK}/t.csv --mode pdr --init 1,2,3,4)
run(2 ${LOCATE} ${rec} --out ${WORK}/t.csv --mode pdr --init 1,abc)
run(2 ${LOCATE} ${rec} --out ${WORK}/t.csv --mode pdr --init 1e300,0)
# NaN, inf and absurd values of any number option are usage errors (exit 2), before any work.
foreach(bad "--rate;nan" "--rate;1e308" "--rate;inf" "--init-time;nan" "--init-sigma;-1" "--declination;1e9"
            "--search-step;1e-9" "--match-interval;nan" "--threads;100000" "--heading-sigma;inf")
  run(2 ${LOCATE} ${rec} --out ${WORK}/t.csv --mode pdr ${bad})
endforeach()
run(1 ${LOCATE} ${WORK}/no_such_recording --out ${WORK}/t.csv --mode pdr)
run(1 ${LOCATE} ${rec} --out ${WORK}/t.csv)  # the default mode (amfm-pdr) needs a map
expect_one_line_error("--mode amfm-pdr needs --map")
run(1 ${LOCATE} ${rec} --out ${WORK}/t.csv --map ${WORK}/no_such_map.json)
expect_one_line_error(".*no_such_map\\.json")
run(1 ${LOCATE} ${rec} --out ${WORK}/t.csv --mode pdr --init-time 99999)
run(1 ${LOCATE} ${rec} --out ${WORK}/t.csv --mode pdr --heading-source orientation)  # the simulated phone has none
if(EXISTS ${WORK}/t.csv)
  message(FATAL_ERROR "partial output after an error")
endif()
run(0 ${LOCATE} ${rec} --out ${WORK}/t.csv --mode pdr --init 10,20,90 --init-time 4)
file(STRINGS ${WORK}/t.csv lines)
list(GET lines 0 header)
if(NOT header MATCHES "^t_s,x_m,y_m,lat_deg,lon_deg,heading_deg,heading_sigma_deg,sigma_m,step_scale,mode,motion,match,match_score$")
  message(FATAL_ERROR "unexpected header: ${header}")
endif()
list(GET lines 1 first)
if(NOT first MATCHES "^4[.0-9]*,10,20,")
  message(FATAL_ERROR "the first epoch is not the start given: ${first}")
endif()
run(1 ${LOCATE} ${rec} --out ${WORK}/t.csv --mode pdr)  # exists, no --force
# Outputs are all or nothing, never an input, never the same file twice.
run(1 ${LOCATE} ${rec} --out ${WORK}/t.csv --mode pdr --force --match-log ${WORK}/t.csv)
expect_one_line_error(".*t\\.csv: given for two outputs")
run(1 ${LOCATE} ${rec} --out ${rec}/truth.csv --mode pdr --force)
expect_one_line_error(".*truth\\.csv: is part of the input")
run(0 ${LOCATE} ${rec} --out ${WORK}/t.csv --mode pdr --force --heading-source magnetometer --rate 2)
run(0 ${EVAL} traj --rec ${rec} --traj ${WORK}/t.csv)

# Matching modes on the scenario's true-field map: every epoch says what the matching did, and
# the attempts are logged. Under the sanitizers (SANITIZED, CI's second stage) the default mode
# only: the other two run there in Locator.LocatesASimulatedWalkInEveryMode, and each full walk
# costs ~45 s under ASan.
set(modes mfm mfm-pdr amfm-pdr)
if(SANITIZED)
  set(modes amfm-pdr)
endif()
foreach(mode ${modes})
  run(0 ${LOCATE} ${rec} --out ${WORK}/m_${mode}.csv --mode ${mode} --map ${WORK}/scen/truth_map.json
      --init 10,20,90 --init-time 4 --threads 2 --match-log ${WORK}/m_${mode}_log.csv)
  if(NOT err MATCHES "matching attempts")
    message(FATAL_ERROR "no matching summary: ${err}")
  endif()
  file(STRINGS ${WORK}/m_${mode}.csv lines)
  list(LENGTH lines n)
  list(REMOVE_AT lines 0)
  foreach(l ${lines})
    if(NOT l MATCHES ",${mode},[a-z]+,(matched|coasting|waiting|rejected|off-map|flat|failed|mag-fault),[-0-9.e]*$")
      message(FATAL_ERROR "bad match column: ${l}")
    endif()
  endforeach()
  file(STRINGS ${WORK}/m_${mode}_log.csv log)
  list(GET log 0 h)
  if(NOT h MATCHES "^t_s,status,accepted,fix_x_m,fix_y_m,")
    message(FATAL_ERROR "unexpected match log header: ${h}")
  endif()
  run(0 ${EVAL} traj --rec ${rec} --traj ${WORK}/m_${mode}.csv)
endforeach()

# The extensions beyond the paper can be switched off (the paper's scheme: position fixes alone,
# xi without the scale), and the log says what each fix did to the heading and the scale.
file(STRINGS ${WORK}/m_amfm-pdr_log.csv log)
list(GET log 0 h)
if(NOT h MATCHES ",dtheta_deg,ds,candidates,heading_sigma_deg,heading_change_deg,decision,chain,nis_pose,at_edge,window_m,widened$")
  message(FATAL_ERROR "the match log lacks the scale / heading / decision columns: ${h}")
endif()
# Each matched attempt says what was done with it; the others say nothing.
list(REMOVE_AT log 0)
foreach(l ${log})
  if(l MATCHES "^[^,]+,ok," AND NOT l MATCHES ",(fix|reseat|rejected|edge|pending),[0-9]+,[-0-9.e]+,[01],[0-9.e]+,[01]$")
    message(FATAL_ERROR "a match without its decision: ${l}")
  endif()
  if(NOT l MATCHES "^[^,]+,ok," AND NOT l MATCHES ",,0,0,0,[0-9.e]+,[01]$")
    message(FATAL_ERROR "a skipped attempt with a decision: ${l}")
  endif()
endforeach()
run(0 ${LOCATE} ${rec} --out ${WORK}/m_paper.csv --map ${WORK}/scen/truth_map.json --init 10,20,90 --init-time 4
    --no-heading-feedback --no-scale-refinement --reseat-after 0 --match-log ${WORK}/m_paper_log.csv)
file(STRINGS ${WORK}/m_paper_log.csv log)
list(REMOVE_AT log 0)
foreach(l ${log})
  # ds is 0 and no heading fix was made (heading sigma 0) in every attempt.
  if(NOT l MATCHES ",[-0-9.e]+,0,[0-9]+,0,[-0-9.e]+,[a-z]*,[0-9]+,0,[01],[0-9.e]+,[01]$" OR l MATCHES ",reseat,")
    message(FATAL_ERROR "the paper's scheme still fits a scale or feeds a heading: ${l}")
  endif()
endforeach()
run(2 ${LOCATE} ${rec} --out ${WORK}/x.csv --mode pdr --track-map ${WORK}/scen/truth_map.json)  # no map to acquire on
run(2 ${LOCATE} ${rec} --out ${WORK}/x.csv --map ${WORK}/scen/truth_map.json --max-rotation 1)
run(2 ${LOCATE} ${rec} --out ${WORK}/x.csv --map ${WORK}/scen/truth_map.json --max-window 0)
run(2 ${LOCATE} ${rec} --out ${WORK}/x.csv --map ${WORK}/scen/truth_map.json --scale-sigma -1)
run(2 ${LOCATE} ${rec} --out ${WORK}/x.csv --map ${WORK}/scen/truth_map.json --min-heading-sigma 0)
run(2 ${LOCATE} ${rec} --out ${WORK}/x.csv --map ${WORK}/scen/truth_map.json --confirm 0)
run(2 ${LOCATE} ${rec} --out ${WORK}/x.csv --map ${WORK}/scen/truth_map.json --chain-tolerance 0)
run(2 ${LOCATE} ${rec} --out ${WORK}/x.csv --map ${WORK}/scen/truth_map.json --pose-gate -1)
run(2 ${LOCATE} ${rec} --out ${WORK}/x.csv --map ${WORK}/scen/truth_map.json --window-edge maybe)
run(2 ${LOCATE} ${rec} --out ${WORK}/x.csv --map ${WORK}/scen/truth_map.json --widen-factor 0.5)
if(EXISTS ${WORK}/x.csv)
  message(FATAL_ERROR "partial output after an error")
endif()

# No --init in a matching mode: anywhere on the map (the particle acquisition, the default; then
# the tile search of the first profile, --acquire tiles); without a heading either, the rows
# before the seeds have none (empty columns).
# Not under the sanitizers: the whole-map search takes 165 s there (13 s here); the bank's seeding
# runs there in HypothesisBank.SeedsAStartAnywhereOnTheMap, run_mfm's bank in
# MfmRun.RealWalkWithoutAHeadingIsFoundByTheBank.
if(SANITIZED)
  return()
endif()
run(0 ${LOCATE} ${rec} --out ${WORK}/anywhere.csv --map ${WORK}/scen/truth_map.json --init-time 4
    --heading-source none --threads 2)
if(NOT err MATCHES "acquired by 16384 particles over [0-9]+ map cells within [0-9.]+ m of the start: one hypothesis at [0-9.]+ s after [0-9.]+ m of walking; [1-9][0-9]* particle fixes")
  message(FATAL_ERROR "no particle acquisition summary: ${err}")
endif()
# The simulated map has no Wi-Fi fingerprints: the run says so and searches the whole map.
if(NOT err MATCHES "no Wi-Fi start \\(the map has no Wi-Fi fingerprints\\): the whole map")
  message(FATAL_ERROR "no word on the Wi-Fi start: ${err}")
endif()
file(STRINGS ${WORK}/anywhere.csv lines)
list(GET lines 0 header)
if(NOT header MATCHES ",match_score,hypotheses,clusters,converged$")
  message(FATAL_ERROR "the bank's columns are missing: ${header}")
endif()
list(GET lines 1 first)
if(NOT first MATCHES "^4[.0-9]*,[-0-9.e]+,[-0-9.e]+,([-0-9.e]+,[-0-9.e]+,)?,,[0-9.e]+,")
  message(FATAL_ERROR "the first epoch (before the seeds) has a heading: ${first}")
endif()
run(0 ${EVAL} traj --rec ${rec} --traj ${WORK}/anywhere.csv)
run(0 ${LOCATE} ${rec} --out ${WORK}/anywhere_tiles.csv --map ${WORK}/scen/truth_map.json --init-time 4
    --heading-source none --threads 2 --acquire tiles)
if(NOT err MATCHES "seeded [0-9]+ hypotheses at [0-9.]+ s from a search of [0-9]+ tiles")
  message(FATAL_ERROR "no seeding summary: ${err}")
endif()
run(2 ${LOCATE} ${rec} --out ${WORK}/x.csv --map ${WORK}/scen/truth_map.json --acquire grid)
run(2 ${LOCATE} ${rec} --out ${WORK}/x.csv --map ${WORK}/scen/truth_map.json --particles 8)
run(2 ${LOCATE} ${rec} --out ${WORK}/x.csv --map ${WORK}/scen/truth_map.json --pf-field-sigma 0)
if(EXISTS ${WORK}/x.csv)
  message(FATAL_ERROR "partial output after an error")
endif()
