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
run(0 ${TOOL} traj --rec ${rec} --traj ${WORK}/traj.csv --cdf ${WORK}/cdf.csv)
if(NOT out MATCHES "rec +4 +3\\.000 +3\\.000 +3\\.000 +3\\.000")
  message(FATAL_ERROR "unexpected truth table:\n${out}")
endif()
foreach(f cdf.csv)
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

# wifi: a map whose four fingerprints lie on the truth's path, scans that repeat them exactly at the
# truth's times: every fix lands on the truth (k = 1), RMS 0, at a signal distance of 0 dB. A recording without scans, and a map
# without fingerprints, are errors naming the file.
set(ERROR_TOOL mfm_eval)
file(COPY ${rec}/ DESTINATION ${WORK}/wrec)
file(WRITE ${WORK}/wrec/wifi.csv "t_s,bssid,freq_MHz,rss_dBm\n0,20:23:00:00:00:01,2437,-50\n0,20:23:00:00:00:02,2437,-60\n0,20:23:00:00:00:03,2437,-70\n1,20:23:00:00:00:01,2437,-60\n1,20:23:00:00:00:02,2437,-60\n1,20:23:00:00:00:03,2437,-60\n2,20:23:00:00:00:01,2437,-70\n2,20:23:00:00:00:02,2437,-60\n2,20:23:00:00:00:03,2437,-50\n3,20:23:00:00:00:01,2437,-80\n3,20:23:00:00:00:02,2437,-70\n3,20:23:00:00:00:03,2437,-40\n")
file(READ ${WORK}/wrec/meta.json meta)
string(REPLACE "\"provenance\":{}" "\"provenance\":{}" meta "${meta}")
string(REPLACE "\"landmarks\":{\"file\":\"landmarks.csv\",\"rate_hz\":0.5}}" "\"landmarks\":{\"file\":\"landmarks.csv\",\"rate_hz\":0.5},\"wifi\":{\"file\":\"wifi.csv\",\"rate_hz\":1}}" meta "${meta}")
file(WRITE ${WORK}/wrec/meta.json "${meta}")
set(map_head [=[{"format":"mfm-map","format_version":1,"frames":{"navigation":"ENU"},"floor":0,"origin":null,"building":"",
 "grid":{"x0_m":0,"y0_m":0,"cell_m":1,"nx":2,"ny":1},"creation":{"interpolation_radius_m":0},"biases":[],"provenance":{},]=])
set(map_layers [=["layers":{"bx_uT":[1,1],"by_uT":[2,2],"bz_uT":[3,3],"count":[0,0],"spread_uT":[null,null]}}]=])
file(WRITE ${WORK}/wifi_map.json "${map_head}
 \"wifi\":{\"access_points\":[\"20:23:00:00:00:01\",\"20:23:00:00:00:02\",\"20:23:00:00:00:03\"],\"fingerprints\":[
  {\"x_m\":0,\"y_m\":3,\"rss_dBm\":[[0,-50],[1,-60],[2,-70]]},{\"x_m\":1,\"y_m\":3,\"rss_dBm\":[[0,-60],[1,-60],[2,-60]]},
  {\"x_m\":2,\"y_m\":3,\"rss_dBm\":[[0,-70],[1,-60],[2,-50]]},{\"x_m\":3,\"y_m\":3,\"rss_dBm\":[[0,-80],[1,-70],[2,-40]]}]},
 ${map_layers}
")
file(WRITE ${WORK}/plain_map.json "${map_head}
 ${map_layers}
")
run(0 ${TOOL} wifi --map ${WORK}/wifi_map.json --k 1 --min-sigma 1 ${WORK}/wrec)
# ... and the fit columns: signal distance 0 dB, every reading on a known access point, no offset.
if(NOT out MATCHES "wrec +4 +0\\.000 +0\\.000 +0\\.000 +0\\.000 +1\\.00 +1\\.000 +0\\.00 +0\\.00 +1\\.000 +0\\.00\n")
  message(FATAL_ERROR "unexpected wifi table:\n${out}")
endif()
run(1 ${TOOL} wifi --map ${WORK}/wifi_map.json ${rec})
expect_one_line_error("${rec}: the recording has no Wi-Fi scans")
run(1 ${TOOL} wifi --map ${WORK}/plain_map.json ${WORK}/wrec)
expect_one_line_error("${WORK}/plain_map.json: the map has no Wi-Fi fingerprints")
