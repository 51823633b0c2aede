cmake_minimum_required(VERSION 3.0.2)
project(hybrid_vs)

find_package(catkin REQUIRED COMPONENTS actionlib_msgs geometry_msgs message_generation std_msgs)

catkin_python_setup()

# The package's own messages (msg/): the Master's selection, the stereo's estimate and the experiment's info.
add_message_files(FILES ExperimentInfo.msg ExperimentTrial.msg MasterSelection.msg StereoEstimate.msg)
# ... its action: a trial's set-up or finish by the simulator's stage ...
add_action_files(FILES TrialStage.action)
# ... and its service: a calibration target placed in the simulated cell.
add_service_files(FILES CalibrationTarget.srv)
generate_messages(DEPENDENCIES actionlib_msgs geometry_msgs std_msgs)

catkin_package(CATKIN_DEPENDS actionlib_msgs geometry_msgs message_runtime std_msgs)

include_directories(${catkin_INCLUDE_DIRS})

# Preloaded by env.sh while ROS stays on loopback: binds to "any address" go to loopback
# (roscpp's XML-RPC server ignores ROS_HOSTNAME).
add_library(${PROJECT_NAME}_loopback SHARED src/native/loopback_bind.c)
target_link_libraries(${PROJECT_NAME}_loopback ${CMAKE_DL_LIBS})
install(TARGETS ${PROJECT_NAME}_loopback LIBRARY DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION})

# Every Python executable in scripts/ (tests/unit/test_package.py checks the list is complete).
catkin_install_python(PROGRAMS
  scripts/calibrate
  scripts/calibrate_cell
  scripts/calibration_publisher
  scripts/etoh_fusion
  scripts/experiment_runner
  scripts/kinect_tracker
  scripts/master
  scripts/pybullet_bridge
  scripts/replanner
  scripts/safety
  scripts/stereo_tracker
  scripts/tracking_runner
  scripts/follow_runner
  scripts/workcell_description
  DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})

install(PROGRAMS scripts/env_loader.sh
  DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})

install(DIRECTORY config launch rviz urdf
  DESTINATION ${CATKIN_PACKAGE_SHARE_DESTINATION})

if(CATKIN_ENABLE_TESTING)
  find_package(rostest REQUIRED)
  find_package(roslaunch REQUIRED)

  file(GLOB HYBRID_VS_ROSTESTS RELATIVE ${PROJECT_SOURCE_DIR} ${PROJECT_SOURCE_DIR}/tests/*.test)
  foreach(test_file ${HYBRID_VS_ROSTESTS})
    add_rostest(${test_file})
  endforeach()

  file(GLOB HYBRID_VS_LAUNCH_FILES RELATIVE ${PROJECT_SOURCE_DIR} ${PROJECT_SOURCE_DIR}/launch/*.launch)
  list(REMOVE_ITEM HYBRID_VS_LAUNCH_FILES launch/real.launch)
  foreach(launch_file ${HYBRID_VS_LAUNCH_FILES})
    roslaunch_add_file_check(${launch_file} USE_TEST_DEPENDENCIES)
  endforeach()
  # real.launch without the drivers, which this machine may not have (ur_robot_driver, kinect2_bridge)
  roslaunch_add_file_check(launch/real.launch USE_TEST_DEPENDENCIES drivers:=false)
endif()
