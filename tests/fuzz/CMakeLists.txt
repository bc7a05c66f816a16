# Fuzz targets: one per parser that takes outside bytes (DESIGN §8). Each fuzz_<name>.cpp defines
# LLVMFuzzerTestOneInput; corpus/<name>/ holds its small checked-in corpus. Two builds:
#  - every build: fuzz_replay_<name> replays corpus/<name> through the target as a ctest (label
#    reliability), so each corpus runs under gcc, and under ASan/UBSan in the sanitize preset;
#  - FACET_FUZZ (preset fuzz, clang-14 + libFuzzer): fuzz_<name> in build-fuzz/bin, which
#    board/host/fuzz.sh runs for a given time.
# Targets: name, then the libraries it needs in an ordinary build.
set(facet_fuzz_targets
  "config|facet_firmware"
  "board|facet_firmware"
  "uri|facet_hal"
  "y4m|facet_hal"
  "model|facet_landmarks"
  "qmodel|facet_landmarks"
  "fmodel|facet_tracker"
  "fits|facet_tracker_bench"
  "image|facet_update"
  "uvc|facet_usb"
  "control|facet_usb"
  "dfu|facet_usb")

# The image target signs with libsodium itself (it re-signs mutated manifests).
pkg_check_modules(SODIUM REQUIRED IMPORTED_TARGET libsodium)

if(FACET_FUZZ)
  # Only the parsers' own firmware sources are compiled here (not the whole firmware).
  set(fw ${PROJECT_SOURCE_DIR}/firmware)
  add_library(facet_fuzz_firmware STATIC ${fw}/src/config.cpp ${fw}/src/json_check.cpp ${fw}/src/board.cpp)
  target_include_directories(facet_fuzz_firmware PUBLIC ${fw}/include ${fw}/src)
  target_link_libraries(facet_fuzz_firmware PUBLIC facet_tracker facet_hal nlohmann_json::nlohmann_json)
  # The update image format and the UVC negotiation alone (no gadget, no engine).
  add_library(facet_fuzz_image STATIC ${fw}/update/image.cpp)
  target_include_directories(facet_fuzz_image PUBLIC ${fw}/include PRIVATE ${fw}/update)
  target_link_libraries(facet_fuzz_image PUBLIC facet_hal PkgConfig::SODIUM)
  # The USB ep0/bulk state machines alone: UVC negotiation, the vendor control protocol, DFU and
  # the FunctionFS ep0 events (with the head tracker's HID reports they answer).
  set(usb ${PROJECT_SOURCE_DIR}/output/usb)
  set(hid ${PROJECT_SOURCE_DIR}/output/hid)
  add_library(facet_fuzz_usb STATIC ${usb}/uvc/control.cpp ${usb}/control.cpp ${usb}/dfu.cpp ${usb}/ffs.cpp
              ${hid}/hid_reports.cpp ${hid}/hid_descriptors.cpp ${PROJECT_SOURCE_DIR}/output/src/pose.cpp)
  target_include_directories(facet_fuzz_usb PUBLIC ${PROJECT_SOURCE_DIR}/output/include)
  target_link_libraries(facet_fuzz_usb PUBLIC facet_tracker facet_hal nlohmann_json::nlohmann_json)
endif()

if(NOT FACET_FUZZ)
  # The model targets' seeds (tiny valid files) are this program's output (see its header).
  add_executable(fuzz_make_model_seeds make_model_seeds.cpp)
  target_link_libraries(fuzz_make_model_seeds PRIVATE facet_tracker_bench)
  set_target_properties(fuzz_make_model_seeds PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
endif()

foreach(entry IN LISTS facet_fuzz_targets)
  string(REPLACE "|" ";" parts "${entry}")
  list(GET parts 0 name)
  list(GET parts 1 lib)
  if(FACET_FUZZ)
    if(lib STREQUAL "facet_firmware")
      set(lib facet_fuzz_firmware)
    elseif(lib STREQUAL "facet_update")
      set(lib facet_fuzz_image)
    elseif(lib STREQUAL "facet_usb")
      set(lib facet_fuzz_usb)
    endif()
    add_executable(fuzz_${name} fuzz_${name}.cpp)
    target_link_libraries(fuzz_${name} PRIVATE ${lib})
    target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer)
    set(target fuzz_${name})
  else()
    add_executable(fuzz_replay_${name} fuzz_${name}.cpp replay_main.cpp)
    target_link_libraries(fuzz_replay_${name} PRIVATE ${lib})
    set_target_properties(fuzz_replay_${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
    add_test(NAME fuzz_corpus_${name} COMMAND fuzz_replay_${name} ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${name})
    set_tests_properties(fuzz_corpus_${name} PROPERTIES LABELS "unit;reliability")
    set(target fuzz_replay_${name})
  endif()
  target_include_directories(${target} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${PROJECT_SOURCE_DIR}/hal/src)
endforeach()
if(NOT FACET_FUZZ)
  target_link_libraries(fuzz_replay_image PRIVATE PkgConfig::SODIUM)
endif()
