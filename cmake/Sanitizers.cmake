# ASan + UBSan for the whole build when INTENTLOOP_SANITIZE is on. UBSan is made
# fatal so that a test that triggers undefined behaviour fails instead of printing.
if(INTENTLOOP_SANITIZE)
  set(_sanitize_flags -fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer)
  add_compile_options(${_sanitize_flags})
  add_link_options(${_sanitize_flags})
endif()
