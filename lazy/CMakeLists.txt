# Lazily loaded shared libraries (lazy.hpp). lipbench_lazy_library(<name> LIBRARY <path to the
# .so> [MATCH <regex>] [EXCLUDE <symbols...>] [MIRROR_DATA <regex>] [INCLUDES <dirs or $<...>>]
# [MIRROR_EXCLUDE <regex>] [ON_LOAD <C function(void* handle), run once after dlopen>]
# [BEFORE_LOAD <C function(), run once right before dlopen>]
# [SOURCES <extra sources>]) generates lipbench_lazy_<name> (alias lipbench::lazy_<name>): a
# trampoline for every function the library exports (names matching MATCH, if given), so that
# whoever links it instead of the real library gets the library loaded on the first call.
# Data symbols cannot be trampolined; MIRROR_DATA mirrors 8-byte data symbols (see hdf5_open.cpp).
# Linking fails with "undefined reference" if code uses an exported data symbol that is not
# mirrored: then link the real library instead, or mirror it.
#
# The trampolines are x86-64 assembly (System V calling convention, ELF, GNU as): LIPBENCH_LAZY is ON by
# default on x86-64 Linux only. Elsewhere (or with -DLIPBENCH_LAZY=OFF) lipbench_lazy_library() links the
# real library instead: the same programs and results, which load these libraries at start-up (and
# OpenBLAS's core type and thread count are then read from the environment when it is loaded).
if(CMAKE_SYSTEM_NAME STREQUAL "Linux" AND CMAKE_SYSTEM_PROCESSOR MATCHES "^(x86_64|AMD64|amd64)$"
   AND CMAKE_SIZEOF_VOID_P EQUAL 8)
  set(lipbench_x86_64 ON)
else()
  set(lipbench_x86_64 OFF)
endif()
option(LIPBENCH_LAZY "Load HDF5, OpenCV, OpenBLAS, eSpeak NG, libsndfile, libsamplerate on first use (x86-64 Linux)"
       ${lipbench_x86_64})
if(LIPBENCH_LAZY AND NOT lipbench_x86_64)
  message(FATAL_ERROR "LIPBENCH_LAZY: the lazy-loading trampolines (lazy/) are x86-64 Linux assembly and this target "
                      "is ${CMAKE_SYSTEM_NAME} ${CMAKE_SYSTEM_PROCESSOR}: configure with -DLIPBENCH_LAZY=OFF")
endif()
if(LIPBENCH_LAZY)
  enable_language(ASM)
endif()
# OpenCV's core (cv::dft for the baselines' features) is used through lipbench_lazy_opencv_core only.
# GLOBAL: its imported targets are visible in every folder (reports/ and tests/ use more modules).
find_package(OpenCV REQUIRED COMPONENTS core GLOBAL)

add_library(lipbench_lazy_common STATIC lazy.cpp)
target_include_directories(lipbench_lazy_common PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(lipbench_lazy_common PUBLIC ${CMAKE_DL_LIBS} Threads::Threads)
lipbench_warnings(lipbench_lazy_common)

function(lipbench_lazy_library name)
  cmake_parse_arguments(L "" "LIBRARY;MATCH;MIRROR_DATA;MIRROR_EXCLUDE;ON_LOAD;BEFORE_LOAD" "EXCLUDE;INCLUDES;SOURCES" ${ARGN})
  set(lib "${L_LIBRARY}")
  if(NOT LIPBENCH_LAZY)  # the portable fallback: the real library, loaded at start-up
    set(p "lipbench_lazy_${name}")
    add_library(${p} INTERFACE)
    add_library(lipbench::lazy_${name} ALIAS ${p})
    target_link_libraries(${p} INTERFACE "${lib}" lipbench_lazy_common)
    if(L_INCLUDES)
      target_include_directories(${p} SYSTEM INTERFACE ${L_INCLUDES})
    endif()
    message(STATUS "lazy ${name}: linked directly (LIPBENCH_LAZY=OFF)")
    return()
  endif()
  if(TARGET "${lib}")  # an imported target: its library file
    foreach(prop IMPORTED_LOCATION_RELEASE IMPORTED_LOCATION_NONE IMPORTED_LOCATION_NOCONFIG IMPORTED_LOCATION)
      get_target_property(loc "${lib}" ${prop})
      if(loc)
        set(lib "${loc}")
        break()
      endif()
    endforeach()
  endif()
  get_filename_component(real "${lib}" REALPATH)
  if(NOT EXISTS "${real}")
    message(FATAL_ERROR "lipbench_lazy_library(${name}): ${L_LIBRARY} not found")
  endif()
  execute_process(COMMAND ${CMAKE_OBJDUMP} -p "${real}" OUTPUT_VARIABLE dyn RESULT_VARIABLE rc)
  string(REGEX MATCH "SONAME +([^\n ]+)" m "${dyn}")
  set(soname "${CMAKE_MATCH_1}")
  if(NOT rc EQUAL 0 OR soname STREQUAL "")
    message(FATAL_ERROR "lipbench_lazy_library(${name}): no SONAME in ${real}")
  endif()
  execute_process(COMMAND ${CMAKE_NM} -D -S --defined-only "${real}" OUTPUT_VARIABLE syms RESULT_VARIABLE rc)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "lipbench_lazy_library(${name}): ${CMAKE_NM} failed on ${real}")
  endif()
  string(REPLACE "\n" ";" lines "${syms}")
  set(funcs "")
  set(mirrors "")
  foreach(line IN LISTS lines)
    # "address [size] type name[@[@]version]"
    if(line MATCHES "^[0-9a-f]+ ([0-9a-f]+ )?([A-Za-z]) ([A-Za-z_][A-Za-z0-9_$.]*)(@.*)?$")
      set(size "${CMAKE_MATCH_1}")
      set(type "${CMAKE_MATCH_2}")
      set(sym "${CMAKE_MATCH_3}")
      # Strong functions only: weak ones are inline functions and template instances (std::
      # among them) that lipbench's objects carry themselves; wrapping those would interpose
      # them for every other library.
      if(type MATCHES "^[Ti]$")
        if((L_MATCH AND NOT sym MATCHES "${L_MATCH}") OR sym MATCHES "^_ZN?K?St|^_ZGV|^_ZT[VISTHW]")
          continue()
        endif()
        list(APPEND funcs "${sym}")
      elseif(L_MIRROR_DATA AND type MATCHES "^[DB]$" AND sym MATCHES "${L_MIRROR_DATA}" AND size MATCHES "^0*8 $"
             AND NOT (L_MIRROR_EXCLUDE AND sym MATCHES "${L_MIRROR_EXCLUDE}"))
        list(APPEND mirrors "${sym}")
      endif()
    endif()
  endforeach()
  list(REMOVE_DUPLICATES funcs)
  list(REMOVE_DUPLICATES mirrors)
  if(L_EXCLUDE)
    list(REMOVE_ITEM funcs ${L_EXCLUDE})
  endif()
  list(LENGTH funcs n)
  if(n EQUAL 0)
    message(FATAL_ERROR "lipbench_lazy_library(${name}): no functions in ${real}")
  endif()

  set(p "lipbench_lazy_${name}")
  set(asm "# Generated by lazy/CMakeLists.txt from ${real} (${soname}): do not edit.\n")
  string(APPEND asm "\t.section .note.GNU-stack,\"\",@progbits\n\t.text\n")
  set(table "\t.data\n\t.balign 8\n\t.globl ${p}_table\n\t.hidden ${p}_table\n${p}_table:\n")
  set(names "")
  set(i 0)
  foreach(sym IN LISTS funcs)
    math(EXPR off "${i} * 8")
    string(APPEND asm "\t.globl ${sym}\n\t.type ${sym}, @function\n${sym}:\n\tjmp *${p}_table+${off}(%rip)\n\t.size ${sym}, .-${sym}\n")
    string(APPEND asm ".L${p}_stub_${i}:\n\tmovl $${i}, %r11d\n\tjmp ${p}_common\n")
    string(APPEND table "\t.quad .L${p}_stub_${i}\n")
    string(APPEND names "    \"${sym}\",\n")
    math(EXPR i "${i} + 1")
  endforeach()
  # First call: save the argument registers, resolve (dlopen + dlsym, patches the table), restore,
  # jump to the real function. Stack: entry rsp = 8 mod 16; rbp + 8 pushes + 128 keeps the call aligned.
  string(APPEND asm "\t.type ${p}_common, @function\n${p}_common:\n"
    "\tpushq %rbp\n\tmovq %rsp, %rbp\n"
    "\tpushq %rdi\n\tpushq %rsi\n\tpushq %rdx\n\tpushq %rcx\n\tpushq %r8\n\tpushq %r9\n\tpushq %rax\n\tpushq %r10\n"
    "\tsubq $128, %rsp\n")
  foreach(x RANGE 7)
    math(EXPR o "${x} * 16")
    string(APPEND asm "\tmovdqu %xmm${x}, ${o}(%rsp)\n")
  endforeach()
  string(APPEND asm "\tmovl %r11d, %edi\n\tcall ${p}_resolve@PLT\n\tmovq %rax, %r11\n")
  foreach(x RANGE 7)
    math(EXPR o "${x} * 16")
    string(APPEND asm "\tmovdqu ${o}(%rsp), %xmm${x}\n")
  endforeach()
  string(APPEND asm "\taddq $128, %rsp\n"
    "\tpopq %r10\n\tpopq %rax\n\tpopq %r9\n\tpopq %r8\n\tpopq %rcx\n\tpopq %rdx\n\tpopq %rsi\n\tpopq %rdi\n"
    "\tpopq %rbp\n\tjmp *%r11\n\t.size ${p}_common, .-${p}_common\n")
  string(APPEND asm "${table}")

  set(cpp "// Generated by lazy/CMakeLists.txt from ${real}: do not edit.\n#include <cstdint>\n\n#include \"lazy/lazy.hpp\"\n\n")
  if(L_ON_LOAD)
    string(APPEND cpp "extern \"C\" void ${L_ON_LOAD}(void* handle);\n\n")
    set(on_load ", ${L_ON_LOAD}")
  else()
    set(on_load ", nullptr")
  endif()
  if(L_BEFORE_LOAD)
    string(APPEND cpp "extern \"C\" void ${L_BEFORE_LOAD}();\n\n")
    string(APPEND on_load ", ${L_BEFORE_LOAD}")
  endif()
  string(APPEND cpp "namespace {\nconstinit lipbench::lazy::Library library(\"${soname}\"${on_load});\nconst char* const kNames[] = {\n${names}};\n}  // namespace\n\n")
  string(APPEND cpp "extern \"C\" {\nextern void* ${p}_table[];\n")
  string(APPEND cpp "void* ${p}_resolve(unsigned i) {\n  void* f = library.symbol(kNames[i]);\n  __atomic_store_n(&${p}_table[i], f, __ATOMIC_RELEASE);\n  return f;\n}\n")
  string(APPEND cpp "void* ${p}_symbol(const char* name) { return library.symbol(name); }\n")
  set(mirror_list "")
  foreach(sym IN LISTS mirrors)
    string(APPEND cpp "int64_t ${sym} = -1;\n")
    string(APPEND mirror_list "    {\"${sym}\", &${sym}},\n")
  endforeach()
  if(mirrors)
    string(APPEND cpp "}\n\nnamespace {\nconst lipbench::lazy::Mirror kMirrors[] = {\n${mirror_list}};\n}  // namespace\n\n")
    string(APPEND cpp "extern \"C\" void ${p}_copy_mirrors() {\n  for (const auto& m : kMirrors) *m.ours = *static_cast<const int64_t*>(library.symbol(m.name));\n}\n")
  else()
    string(APPEND cpp "}\n")
  endif()

  set(out "${CMAKE_CURRENT_BINARY_DIR}/${p}")
  file(WRITE "${out}.S.new" "${asm}")
  file(WRITE "${out}.cpp.new" "${cpp}")
  configure_file("${out}.S.new" "${out}.S" COPYONLY)  # rewritten only when changed
  configure_file("${out}.cpp.new" "${out}.cpp" COPYONLY)
  set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS "${real}")
  add_library(${p} STATIC "${out}.S" "${out}.cpp" ${L_SOURCES})
  add_library(lipbench::lazy_${name} ALIAS ${p})
  set_source_files_properties("${out}.S" PROPERTIES LANGUAGE ASM)
  target_link_libraries(${p} PUBLIC lipbench_lazy_common)
  if(L_INCLUDES)
    target_include_directories(${p} SYSTEM INTERFACE ${L_INCLUDES})
  endif()
  list(LENGTH mirrors nm)
  message(STATUS "lazy ${soname}: ${n} functions, ${nm} mirrored data symbols")
endfunction()

set(libdir /usr/lib/${CMAKE_LIBRARY_ARCHITECTURE})
lipbench_lazy_library(hdf5 LIBRARY ${HDF5_C_LIBRARY_hdf5}
  EXCLUDE H5open
  MIRROR_DATA "^(H5E_[A-Z_]+|H5P_(CLS|LST)_[A-Z_]+_ID|H5T_(C|FORTRAN|IEEE|NATIVE|STD|UNIX|VAX)_[A-Z0-9_]+)_g$"
  MIRROR_EXCLUDE "_(ALIGN|INF)_g$" SOURCES hdf5_open.cpp INCLUDES ${HDF5_INCLUDE_DIRS})
lipbench_lazy_library(opencv_core LIBRARY opencv_core
  INCLUDES $<TARGET_PROPERTY:opencv_core,INTERFACE_INCLUDE_DIRECTORIES>)
lipbench_lazy_library(openblas LIBRARY ${OPENBLAS_LINK_LIBRARIES} MATCH "^(cblas_|openblas_|goto_)"
  ON_LOAD lipbench_lazy_openblas_loaded BEFORE_LOAD lipbench_lazy_openblas_before_load SOURCES openblas_loaded.cpp
  INCLUDES $<TARGET_PROPERTY:PkgConfig::OPENBLAS,INTERFACE_INCLUDE_DIRECTORIES>)
lipbench_lazy_library(espeak LIBRARY ${ESPEAK_LINK_LIBRARIES}
  INCLUDES $<TARGET_PROPERTY:PkgConfig::ESPEAK,INTERFACE_INCLUDE_DIRECTORIES>)
lipbench_lazy_library(sndfile LIBRARY ${SNDFILE_LINK_LIBRARIES}
  INCLUDES $<TARGET_PROPERTY:PkgConfig::SNDFILE,INTERFACE_INCLUDE_DIRECTORIES>)
lipbench_lazy_library(samplerate LIBRARY ${SAMPLERATE_LINK_LIBRARIES}
  INCLUDES $<TARGET_PROPERTY:PkgConfig::SAMPLERATE,INTERFACE_INCLUDE_DIRECTORIES>)
