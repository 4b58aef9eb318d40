# mfm_eval on hand-made inputs with known answers: a recording whose truth runs 3 m north of the
# trajectory gives RMS = 68 % = 95 % = max = 3 m; usage and input errors exit non-zero.
include(${CMAKE_CURRENT_LIST_DIR}/cli_common.cmake)
macro(run expect_code)
  expect_exit(${expect_code} ${ARGN})
endmacro()

file(REMOVE_RECURSE ${WORK})
file(MAKE_DIRECTORY ${WORK}/rec)
set(rec ${WORK}/rec)
file(WRITE ${rec}/acc.csv "t_s,ax_mps2,ay_mps2,az_mps2\n0,0,0,9.8\n1,0,0,9.8\n")
file(WRITE ${rec}/gyro.csv "t_s,wx_radps,wy_radps,wz_radps\n0,0,0,0\n1,0,0,0\n")
file(WRITE ${rec}/mag.csv "t_s,mx_uT,my_uT,mz_uT\n0,0,20,-40\n1,0,20,-40\n")
file(WRITE ${rec}/truth.csv "t_s,x_m,y_m,z_m,qw,qx,qy,qz\n0,0,3,1.3,1,0,0,0\n1,1,3,1.3,1,0,0,0\n2,2,3,1.3,1,0,0,0\n3,3,3,1.3,1,0,0,0\n")
file(WRITE ${rec}/landmarks.csv "t_s,x_m,y_m,floor\n0.5,0.5,4,0\n2.5,2.5,3,0\n")
file(WRITE ${rec}/meta.json [=[{"format":"mfm-recording","format_version":1,
 "device":{"manufacturer":"acme","model":"x","android_api":0},"origin":null,"building":"",
 "frames":{"navigation":"ENU","body":"android_device","quaternion":"q_b_n"},
 "streams":{"acc":{"file":"acc.csv","rate_hz":1},"gyro":{"file":"gyro.csv","rate_hz":1},"mag":{"file":"mag.csv","rate_hz":1},
  "truth":{"file":"truth.csv","rate_hz":1},"landmarks":{"file":"landmarks.csv","rate_hz":0.5}},"provenance":{}}
]=])
file(WRITE ${WORK}/traj.csv "t_s,x_m,y_m,heading_deg,mode\n0,0,0,90,pdr\n3,3,0,90,matched\n")

run(0 ${TOOL} --help)
run(2 ${TOOL})
run(0 ${TOOL} traj --rec ${rec} --traj ${WORK}/traj.csv --cdf ${WORK}/cdf.csv --plot-dir ${WORK}/plots)
if(NOT out MATCHES "rec +4 +3\\.000 +3\\.000 +3\\.000 +3\\.000")
  message(FATAL_ERROR "unexpected truth table:\n${out}")
endif()
foreach(f cdf.csv plots/rec.png plots/cdf.png)
  if(NOT EXISTS ${WORK}/${f})
    message(FATAL_ERROR "missing output ${f}")
  endif()
endforeach()
# Landmarks: errors 4 m and 3 m -> RMS sqrt(12.5) = 3.536, max 4.
run(0 ${TOOL} traj --reference landmarks --rec ${rec} --traj ${WORK}/traj.csv)
if(NOT out MATCHES "rec +2 +3\\.536 .* 4\\.000")
  message(FATAL_ERROR "unexpected landmark table:\n${out}")
endif()
# Outputs are not overwritten without --force.
run(1 ${TOOL} traj --rec ${rec} --traj ${WORK}/traj.csv --cdf ${WORK}/cdf.csv)
# Bad input: a trajectory whose time goes backwards names file, line and field.
file(WRITE ${WORK}/bad.csv "t_s,x_m,y_m\n0,0,0\n-1,1,0\n")
run(1 ${TOOL} traj --rec ${rec} --traj ${WORK}/bad.csv)
if(NOT err MATCHES "bad\\.csv:3: field 't_s': backward timestamp")
  message(FATAL_ERROR "unexpected error: ${err}")
endif()
run(1 ${TOOL} traj --rec ${rec} --traj ${WORK}/traj.csv --rec ${rec})
run(1 ${TOOL} field --map ${WORK}/nothere.json ${rec})
if(NOT err MATCHES "nothere\\.json")
  message(FATAL_ERROR "the error must name the missing map: ${err}")
endif()
