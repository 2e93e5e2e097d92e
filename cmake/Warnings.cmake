# Project-wide warnings, applied through an interface target so that third-party
# code (generated DDS sources, system headers) is not affected.
add_library(intentloop_warnings INTERFACE)
target_compile_options(intentloop_warnings INTERFACE
  $<$<COMPILE_LANGUAGE:CXX>:-Wall -Wextra -Wpedantic -Wshadow -Wconversion -Wno-sign-conversion
                             -Wno-missing-field-initializers -Wnon-virtual-dtor -Wold-style-cast -Woverloaded-virtual>)
