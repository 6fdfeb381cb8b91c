/* prefix.h: the kamdtw core's global functions under FMI2_FUNCTION_PREFIX. Compiled into an FMU for
 * static linking, each FMU has its own copy of the core: its names carry the FMU's prefix, as the
 * FMI layer's, common/'s and robot/'s do, so that they clash neither with a host's functions nor
 * with another FMU's copy. Included first by every header of kamdtw/; the core library (libkamdtw)
 * is built without the prefix and keeps the plain names. */
#ifndef KAMDTW_PREFIX_H
#define KAMDTW_PREFIX_H

#ifdef FMI2_FUNCTION_PREFIX
#define KAMDTW_PASTE_(a, b) a##b
#define KAMDTW_PASTE(a, b) KAMDTW_PASTE_(a, b)
#define kamdtw_detector_append_observed KAMDTW_PASTE(FMI2_FUNCTION_PREFIX, kamdtw_detector_append_observed)
#define kamdtw_detector_clear_reference KAMDTW_PASTE(FMI2_FUNCTION_PREFIX, kamdtw_detector_clear_reference)
#define kamdtw_detector_clear_window KAMDTW_PASTE(FMI2_FUNCTION_PREFIX, kamdtw_detector_clear_window)
#define kamdtw_detector_free KAMDTW_PASTE(FMI2_FUNCTION_PREFIX, kamdtw_detector_free)
#define kamdtw_detector_init KAMDTW_PASTE(FMI2_FUNCTION_PREFIX, kamdtw_detector_init)
#define kamdtw_detector_matcher KAMDTW_PASTE(FMI2_FUNCTION_PREFIX, kamdtw_detector_matcher)
#define kamdtw_detector_memory KAMDTW_PASTE(FMI2_FUNCTION_PREFIX, kamdtw_detector_memory)
#define kamdtw_detector_observe KAMDTW_PASTE(FMI2_FUNCTION_PREFIX, kamdtw_detector_observe)
#define kamdtw_detector_observe_motion KAMDTW_PASTE(FMI2_FUNCTION_PREFIX, kamdtw_detector_observe_motion)
#define kamdtw_detector_push_observed KAMDTW_PASTE(FMI2_FUNCTION_PREFIX, kamdtw_detector_push_observed)
#define kamdtw_detector_restore KAMDTW_PASTE(FMI2_FUNCTION_PREFIX, kamdtw_detector_restore)
#define kamdtw_detector_save KAMDTW_PASTE(FMI2_FUNCTION_PREFIX, kamdtw_detector_save)
#define kamdtw_detector_state_size KAMDTW_PASTE(FMI2_FUNCTION_PREFIX, kamdtw_detector_state_size)
#define kamdtw_detector_step KAMDTW_PASTE(FMI2_FUNCTION_PREFIX, kamdtw_detector_step)
#define kamdtw_dtw KAMDTW_PASTE(FMI2_FUNCTION_PREFIX, kamdtw_dtw)
#define kamdtw_dtw_strips KAMDTW_PASTE(FMI2_FUNCTION_PREFIX, kamdtw_dtw_strips)
#define kamdtw_forward KAMDTW_PASTE(FMI2_FUNCTION_PREFIX, kamdtw_forward)
#define kamdtw_lever_lengths KAMDTW_PASTE(FMI2_FUNCTION_PREFIX, kamdtw_lever_lengths)
#define kamdtw_matcher_name KAMDTW_PASTE(FMI2_FUNCTION_PREFIX, kamdtw_matcher_name)
#define kamdtw_mdtw KAMDTW_PASTE(FMI2_FUNCTION_PREFIX, kamdtw_mdtw)
#define kamdtw_mdtw_first_row KAMDTW_PASTE(FMI2_FUNCTION_PREFIX, kamdtw_mdtw_first_row)
#define kamdtw_mdtw_full KAMDTW_PASTE(FMI2_FUNCTION_PREFIX, kamdtw_mdtw_full)
#define kamdtw_mdtw_lanes KAMDTW_PASTE(FMI2_FUNCTION_PREFIX, kamdtw_mdtw_lanes)
#define kamdtw_mdtw_lanes_workspace_size KAMDTW_PASTE(FMI2_FUNCTION_PREFIX, kamdtw_mdtw_lanes_workspace_size)
#define kamdtw_mdtw_strips KAMDTW_PASTE(FMI2_FUNCTION_PREFIX, kamdtw_mdtw_strips)
#define kamdtw_mdtw_workspace_size KAMDTW_PASTE(FMI2_FUNCTION_PREFIX, kamdtw_mdtw_workspace_size)
#define kamdtw_motion_filter_init KAMDTW_PASTE(FMI2_FUNCTION_PREFIX, kamdtw_motion_filter_init)
#define kamdtw_motion_filter_push KAMDTW_PASTE(FMI2_FUNCTION_PREFIX, kamdtw_motion_filter_push)
#define kamdtw_motion_filter_reset KAMDTW_PASTE(FMI2_FUNCTION_PREFIX, kamdtw_motion_filter_reset)
#define kamdtw_normalize KAMDTW_PASTE(FMI2_FUNCTION_PREFIX, kamdtw_normalize)
#define kamdtw_payload_levers KAMDTW_PASTE(FMI2_FUNCTION_PREFIX, kamdtw_payload_levers)
#define kamdtw_pose_from_xyz_rpy KAMDTW_PASTE(FMI2_FUNCTION_PREFIX, kamdtw_pose_from_xyz_rpy)
#define kamdtw_profile_free KAMDTW_PASTE(FMI2_FUNCTION_PREFIX, kamdtw_profile_free)
#define kamdtw_profile_parse KAMDTW_PASTE(FMI2_FUNCTION_PREFIX, kamdtw_profile_parse)
#define kamdtw_profile_read KAMDTW_PASTE(FMI2_FUNCTION_PREFIX, kamdtw_profile_read)
#define kamdtw_profile_row KAMDTW_PASTE(FMI2_FUNCTION_PREFIX, kamdtw_profile_row)
#define kamdtw_reference_parse KAMDTW_PASTE(FMI2_FUNCTION_PREFIX, kamdtw_reference_parse)
#define kamdtw_reference_read KAMDTW_PASTE(FMI2_FUNCTION_PREFIX, kamdtw_reference_read)
#define kamdtw_reference_table_free KAMDTW_PASTE(FMI2_FUNCTION_PREFIX, kamdtw_reference_table_free)
#define kamdtw_reference_write KAMDTW_PASTE(FMI2_FUNCTION_PREFIX, kamdtw_reference_write)
#define kamdtw_signed_levers KAMDTW_PASTE(FMI2_FUNCTION_PREFIX, kamdtw_signed_levers)
#define kamdtw_strips_best KAMDTW_PASTE(FMI2_FUNCTION_PREFIX, kamdtw_strips_best)
#define kamdtw_strips_hide KAMDTW_PASTE(FMI2_FUNCTION_PREFIX, kamdtw_strips_hide)
#define kamdtw_strips_reference_put KAMDTW_PASTE(FMI2_FUNCTION_PREFIX, kamdtw_strips_reference_put)
#define kamdtw_strips_reference_size KAMDTW_PASTE(FMI2_FUNCTION_PREFIX, kamdtw_strips_reference_size)
#define kamdtw_strips_supported KAMDTW_PASTE(FMI2_FUNCTION_PREFIX, kamdtw_strips_supported)
#define kamdtw_strips_workspace_size KAMDTW_PASTE(FMI2_FUNCTION_PREFIX, kamdtw_strips_workspace_size)
#define kamdtw_tcp_acceleration KAMDTW_PASTE(FMI2_FUNCTION_PREFIX, kamdtw_tcp_acceleration)
#endif

#endif
