# mfm_map on tiny hand-made recordings with known answers: a map built with zero bias, one built
# with the bias calibrated (Eqs. 1-5) from 8 exact attitudes, their difference (zero) (pictures: python -m mfm, python/tests);
# usage errors exit 2; bad input and missing poses exit 1 with one line and no output file.
# Optional: -DDATA_DIR=... runs the Aalto measurement once (skipped if the data is not there).
include(${CMAKE_CURRENT_LIST_DIR}/cli_common.cmake)
macro(run expect_code)
  expect_exit(${expect_code} ${TOOL} ${ARGN})
endmacro()
macro(expect_no file)
  if(EXISTS ${file})
    message(FATAL_ERROR "partial output after an error: ${file}")
  endif()
endmacro()
set(ERROR_TOOL mfm_map)

file(REMOVE_RECURSE ${WORK})

# A path of 8 poses 0.1 s apart: east along y = 0, back west along y = 0.3 (0.3 m cells: 3 x 2,
# every cell measured). Positions x,y and times are exact decimal strings shared by all streams.
set(times 0 0.1 0.2 0.3 0.4 0.5 0.6 0.7)
set(xy "0,0" "0.2,0" "0.4,0" "0.6,0" "0.6,0.3" "0.4,0.3" "0.2,0.3" "0,0.3")
# Eight attitudes q_b_n (w,x,y,z): identity, yaw 90/180/270, roll +-90 about x, +-90 about y; their
# mean rotation is diag(0.25, 0.25, 0.5), so the bias is observable (conditioning 0.5).
set(h 0.7071067811865476)
set(quats "1,0,0,0" "${h},0,0,${h}" "0,0,0,1" "${h},0,0,-${h}" "${h},${h},0,0" "${h},-${h},0,0" "${h},0,${h},0" "${h},0,-${h},0")
# B_n = (0, 20, -40) uT, bias b = (5, -3, 2): m = C_n_b B_n + b for each attitude above.
set(mags "5,17,-38" "25,-3,-38" "5,-23,-38" "-15,-3,-38" "5,-43,-18" "5,37,22" "45,17,2" "-35,17,2")

set(poses_flat "t_s,x_m,y_m,z_m,qw,qx,qy,qz\n")
set(poses_rot "t_s,x_m,y_m,z_m,qw,qx,qy,qz\n")
set(mag_flat "t_s,mx_uT,my_uT,mz_uT\n")
set(mag_rot "t_s,mx_uT,my_uT,mz_uT\n")
foreach(i RANGE 7)
  list(GET times ${i} t)
  list(GET xy ${i} p)
  list(GET quats ${i} q)
  list(GET mags ${i} m)
  string(APPEND poses_flat "${t},${p},1.3,1,0,0,0\n")
  string(APPEND poses_rot "${t},${p},1.3,${q}\n")
  string(APPEND mag_flat "${t},0,20,-40\n")
  string(APPEND mag_rot "${t},${m}\n")
endforeach()

# write_rec(name pose_stream pose_file pose_text mag_text): a recording with one pose stream.
function(write_rec name pose_stream pose_file pose_text mag_text)
  set(d ${WORK}/${name})
  file(MAKE_DIRECTORY ${d})
  file(WRITE ${d}/acc.csv "t_s,ax_mps2,ay_mps2,az_mps2\n0,0,0,9.8\n0.7,0,0,9.8\n")
  file(WRITE ${d}/gyro.csv "t_s,wx_radps,wy_radps,wz_radps\n0,0,0,0\n0.7,0,0,0\n")
  file(WRITE ${d}/mag.csv "${mag_text}")
  file(WRITE ${d}/${pose_file} "${pose_text}")
  file(WRITE ${d}/meta.json "{\"format\":\"mfm-recording\",\"format_version\":1,
 \"device\":{\"manufacturer\":\"acme\",\"model\":\"x\",\"android_api\":0},\"origin\":null,\"building\":\"lab\",
 \"frames\":{\"navigation\":\"ENU\",\"body\":\"android_device\",\"quaternion\":\"q_b_n\"},
 \"streams\":{\"acc\":{\"file\":\"acc.csv\",\"rate_hz\":1},\"gyro\":{\"file\":\"gyro.csv\",\"rate_hz\":1},
  \"mag\":{\"file\":\"mag.csv\",\"rate_hz\":10},\"${pose_stream}\":{\"file\":\"${pose_file}\",\"rate_hz\":10}},\"provenance\":{}}\n")
endfunction()
write_rec(flat reference_poses reference_poses.csv "${poses_flat}" "${mag_flat}")
write_rec(rot reference_poses reference_poses.csv "${poses_rot}" "${mag_rot}")
write_rec(simonly truth truth.csv "${poses_flat}" "${mag_flat}")
string(REPLACE "0.1,0,20,-40" "0.1,0,nan,-40" mag_bad "${mag_flat}")
write_rec(bad reference_poses reference_poses.csv "${poses_flat}" "${mag_bad}")

# --- usage --------------------------------------------------------------------------------------
run(0 --help)
foreach(cmd build diff aalto)
  if(NOT out MATCHES "${cmd}")
    message(FATAL_ERROR "--help does not list ${cmd}:\n${out}")
  endif()
endforeach()
run(0 build --help)
if(NOT out MATCHES "--poses" OR NOT out MATCHES "truth" OR NOT out MATCHES "--bias")
  message(FATAL_ERROR "build --help incomplete:\n${out}")
endif()
run(2)
run(2 build ${WORK}/flat)                                           # --out is required
run(2 build --out ${WORK}/x.json)                                   # no recording
run(2 build --out ${WORK}/x.json --poses teleport ${WORK}/flat)     # unknown pose source
run(2 build --out ${WORK}/x.json --bias maybe ${WORK}/flat)
run(2 build --out ${WORK}/x.json --cell 0 ${WORK}/flat)
run(2 build --out ${WORK}/x.json --radius -1 ${WORK}/flat)
run(2 build --out ${WORK}/x.json --cell nan ${WORK}/flat)
run(2 build --out ${WORK}/x.json --cell 1e-6 ${WORK}/flat)        # a grid of 10^12 cells
run(2 build --out ${WORK}/x.json --vertical-uT inf ${WORK}/flat)
run(2 build --out ${WORK}/x.json --field spline ${WORK}/flat)      # unknown field model
run(1 build --out ${WORK}/x.json --bias overlap ${WORK}/flat)      # one recording: nothing to overlap
expect_one_line_error(".*overlap calibration needs two recordings or more")
run(2 diff ${WORK}/a.json)
expect_no(${WORK}/x.json)

# --- build: zero bias, known field ----------------------------------------------------------------
run(0 build --out ${WORK}/flat.json --bias zero ${WORK}/flat)
foreach(pat "grid: 0\\.90 m x 0\\.60 m = 0\\.54 m2 \\(3 x 2 cells" "cells: 6 measured, 0 interpolated .* 6 total"
            "flat +reference +8 +8 +8 +0 +\\(0\\.00, 0\\.00, 0\\.00\\) +zero"
            "area: 0\\.5 m2 valid \\(0\\.5 m2 measured\\)")
  if(NOT out MATCHES "${pat}")
    message(FATAL_ERROR "unexpected build report (no '${pat}'):\n${out}")
  endif()
endforeach()
file(READ ${WORK}/flat.json map)
if(NOT map MATCHES "\"by_uT\": \\[20\\.0,20\\.0,20\\.0,20\\.0,20\\.0,20\\.0\\]" OR NOT map MATCHES "\"count\": \\[1,2,1,1,2,1\\]")
  message(FATAL_ERROR "unexpected map:\n${map}")
endif()
# The Gaussian-process field model: the same cells, the model and a predictive sd in the file.
run(0 build --out ${WORK}/flat_gp.json --bias zero --field gp ${WORK}/flat)
file(READ ${WORK}/flat_gp.json map_gp)
if(NOT out MATCHES "field model: Gaussian process over 8 samples of 1 source" OR NOT out MATCHES "cells: 6 measured" OR
   NOT map_gp MATCHES "\"field_model\":\"gp\"" OR NOT map_gp MATCHES "\"field_sd_uT\": \[[0-9]")
  message(FATAL_ERROR "unexpected GP build:\n${out}\n${map_gp}")
endif()
if(map MATCHES "field_sd_uT" OR map MATCHES "field_model")
  message(FATAL_ERROR "the paper's map holds GP fields:\n${map}")
endif()
run(1 build --out ${WORK}/flat.json --bias zero ${WORK}/flat)       # exists, no --force
expect_one_line_error(".*flat\\.json: already exists")
run(0 build --out ${WORK}/flat.json --bias zero --force ${WORK}/flat)

# --- build: calibrated bias -----------------------------------------------------------------------
run(0 build --out ${WORK}/rot.json ${WORK}/rot)
if(NOT out MATCHES "rot +reference +8 +8 +8 +0 +\\(5\\.00, -3\\.00, 2\\.00\\) +observable \\(conditioning 0\\.5")
  message(FATAL_ERROR "unexpected calibrated build report:\n${out}")
endif()
file(READ ${WORK}/rot.json map)
# The bias is within Eq. 4's threshold (1e-3 uT) of (5, -3, 2): accept either side.
if(NOT map MATCHES "\"biases\": \\[{\"bias_b_uT\":\\[(4\\.99|5\\.00)[0-9]*,-(2\\.99|3\\.00)[0-9]*,(1\\.99|2\\.00)[0-9]*\\],\"recording\":\"rot\"}\\]")
  message(FATAL_ERROR "unexpected biases in the calibrated map:\n${map}")
endif()

# Diff: the two maps hold the same field (to the calibration's threshold) on 6 common cells.
run(0 diff ${WORK}/flat.json ${WORK}/rot.json)
if(NOT out MATCHES "common cells: 6 of 6 valid cells of A \\(6 where B is measured, 0 where B is interpolated\\)" OR
   NOT out MATCHES "Magnitude +6 +-?0\\.00[0-9] +0\\.00[0-9] " OR NOT out MATCHES "Magnitude \\(B measured\\) +6 ")
  message(FATAL_ERROR "unexpected diff:\n${out}")
endif()

# An output never replaces an input, nor, with --force, a file of another kind.
file(WRITE ${WORK}/flat.png "a user's picture\n")
file(SHA256 ${WORK}/flat/meta.json flat_sha)
run(1 build --out ${WORK}/flat --bias zero --force ${WORK}/flat)
expect_one_line_error(".*flat: is an input of this command")
run(1 build --out ${WORK}/flat.png --bias zero --force ${WORK}/flat)
expect_one_line_error(".*flat\\.png: exists and is not a map file")
run(1 build --out ${WORK} --bias zero --force ${WORK}/flat)
expect_one_line_error(".*: holds the input")
file(SHA256 ${WORK}/flat/meta.json flat_sha2)
if(NOT flat_sha STREQUAL flat_sha2 OR NOT EXISTS ${WORK}/flat.png)
  message(FATAL_ERROR "an input or another kind of file was replaced")
endif()

# --- errors: one line, exit 1, no output ----------------------------------------------------------
# The flat recording never turns: its bias is not observable.
run(1 build --out ${WORK}/e1.json ${WORK}/flat)
expect_one_line_error("flat \\(reference poses\\): magnetometer bias NOT OBSERVABLE")
expect_no(${WORK}/e1.json)
# A recording without the requested poses is named.
run(1 build --out ${WORK}/e2.json --bias zero ${WORK}/flat ${WORK}/simonly)
expect_one_line_error("simonly: no survey pose source: .* no reference poses")  # auto never takes truth
run(1 build --out ${WORK}/e2.json --bias zero --poses reference ${WORK}/flat ${WORK}/simonly)
expect_one_line_error("simonly: no reference poses")
expect_no(${WORK}/e2.json)
run(0 build --out ${WORK}/sim.json --bias zero --poses truth ${WORK}/simonly)
run(1 build --out ${WORK}/e3.json --bias zero --poses truth ${WORK}/flat)
expect_one_line_error("flat: no truth poses")
expect_no(${WORK}/e3.json)
# Bad input names file, line and field.
run(1 build --out ${WORK}/e4.json --bias zero ${WORK}/flat ${WORK}/bad)
expect_one_line_error(".*bad/mag\\.csv:3: field 'my_uT'")
expect_no(${WORK}/e4.json)
run(1 build --out ${WORK}/e5.json --bias zero ${WORK}/nothere)
expect_no(${WORK}/e5.json)
run(1 diff ${WORK}/flat.json ${WORK}/nothere.json)
file(WRITE ${WORK}/broken.json "{\"format\":\"mfm-map\"}\n")
run(1 diff ${WORK}/flat.json ${WORK}/broken.json)
expect_one_line_error(".*broken\\.json:0: field")
run(1 aalto --data ${WORK}/nothere)
expect_one_line_error(".*nothere/1-time\\.csv:0:")
run(2 aalto --data ${WORK}/nothere --train 0)

# --- Aalto (real data, if present) ----------------------------------------------------------------
if(DATA_DIR AND EXISTS ${DATA_DIR}/aalto_magnetic/invensense/4-mag.csv)
  run(0 aalto --data ${DATA_DIR}/aalto_magnetic/invensense --test 4 --out ${WORK}/aalto.json)
  if(NOT out MATCHES "test 4: 7332 samples, 7332 covered" OR NOT EXISTS ${WORK}/aalto.json)
    message(FATAL_ERROR "unexpected aalto report:\n${out}")
  endif()
  string(REGEX MATCH "bilinear z +7332 +-?[0-9.]+ +([0-9.]+)" z_cell "${out}")
  set(z_cell ${CMAKE_MATCH_1})
else()
  message(STATUS "Aalto data not found under '${DATA_DIR}': aalto run skipped")
endif()
# The GP's vertical component along sequence 4 (3.32 uT when written) against the cell means' (4.24);
# not under the sanitizers (SANITIZED, CI's second stage: the small GP build above drives its code).
if(DATA_DIR AND EXISTS ${DATA_DIR}/aalto_magnetic/invensense/4-mag.csv AND NOT SANITIZED)
  run(0 aalto --data ${DATA_DIR}/aalto_magnetic/invensense --test 4 --field gp)
  string(REGEX MATCH "bilinear z +7332 +-?[0-9.]+ +([0-9.]+)" z_gp "${out}")
  set(z_gp ${CMAKE_MATCH_1})
  if(NOT out MATCHES "field model: Gaussian process over 27384 samples of 3 source" OR NOT z_gp OR NOT z_cell OR
     NOT z_gp LESS z_cell)
    message(FATAL_ERROR "the GP does not predict sequence 4's vertical field better (GP '${z_gp}', cells '${z_cell}'):\n${out}")
  endif()
endif()
