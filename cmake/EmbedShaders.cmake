# Embeds the GLSL sources of shaders/ into the library (shared/docs/DESIGN.md: the files are the
# truth, the library embeds them, OSG_FILE_PATH overrides them).
#
# Two roles in one file:
#   include(EmbedShaders) + osgclouds_embed_shaders(<target> <shader dir> <generated .cpp>
#                                                    [NAMESPACE <ns>])
#       at configure time: adds a build step that regenerates the .cpp whenever a shader (or this
#       script) changes, and adds the .cpp to <target>. The shader list is globbed with
#       CONFIGURE_DEPENDS, so a new shader file re-runs the configure step by itself. The table is
#       osgClouds::<ns>::kEmbeddedShaders (plugin/osgClouds/render/EmbeddedShaders.h), <ns> = detail by
#       default (the library's; tests embed fixtures under another name).
#   cmake -DSHADER_DIR=<dir> -DOUTPUT=<file.cpp> [-DNAMESPACE=<ns>] -P EmbedShaders.cmake
#       at build time: writes the .cpp.
#
# Every shaders/*.glsl, *.vert and *.frag becomes two strings: the file's own text ("raw", what
# the run-time flattener resolves includes from) and its flattened text ("flat", self-contained).
#
# Flattening (the same rules as flattenShaderIncludes in plugin/osgClouds/render/Shaders.cpp; the test
# test_shaders holds the two to each other):
#   - line endings become "\n" and every line, the last one included, ends with "\n";
#   - a line that is exactly `#pragma include <name>` (spaces or tabs around the tokens; name of
#     letters, digits, '_', '.', '-') is replaced by
#         // osgClouds: begin <name> (source string <K>)
#         #line 1 <K>
#         <the flattened text of <name>>
#         #line <L + 1> <P>
#     where L is the directive's line, P the source-string number of the including file (0 for the
#     shader itself) and K = 1, 2, ... numbers the included files in order of first inclusion, so
#     a compile error in an included file is reported against that file's own line numbers;
#   - each file is included once per shader; a second `#pragma include` of it (or of the shader
#     itself) becomes the line "// osgClouds: <name> is already included above";
#   - a missing include is a build error here (a shipped shader must be complete); at run time it
#     becomes an #error line instead (see <osgClouds/Shaders>).
#
# Raw-string literals: each text is split at line ends into chunks of at most 12000 characters
# (below every compiler's limit on one literal) written as R"<delim>(...)<delim>", with a
# delimiter that does not occur in the text as ")<delim>\"".

if(CMAKE_SCRIPT_MODE_FILE)
    # Run by -P: policies (IN_LIST) as the project's; functions record them where defined.
    cmake_minimum_required(VERSION 3.20)
endif()

# The files of <dir> that are shaders, as glob patterns (a function, not a variable: the callers
# live in other directories' scopes).
function(_osgclouds_shader_patterns dir out_var)
    set(${out_var} "${dir}/*.glsl" "${dir}/*.vert" "${dir}/*.frag" PARENT_SCOPE)
endfunction()

function(osgclouds_embed_shaders target shader_dir output)
    cmake_parse_arguments(EMBED "" "NAMESPACE" "" ${ARGN})
    if(NOT EMBED_NAMESPACE)
        set(EMBED_NAMESPACE detail)
    endif()
    # This file, wherever the function is called from (a variable set at include time would be
    # scoped to the including directory).
    set(script "${CMAKE_CURRENT_FUNCTION_LIST_FILE}")
    _osgclouds_shader_patterns("${shader_dir}" patterns)
    file(GLOB shaders CONFIGURE_DEPENDS ${patterns})
    if(NOT shaders)
        message(FATAL_ERROR "osgClouds: no shaders in ${shader_dir}")
    endif()
    add_custom_command(OUTPUT "${output}"
        COMMAND ${CMAKE_COMMAND} "-DSHADER_DIR=${shader_dir}" "-DOUTPUT=${output}" "-DNAMESPACE=${EMBED_NAMESPACE}"
                -P "${script}"
        DEPENDS ${shaders} "${script}"
        COMMENT "Embedding the shaders of ${shader_dir}"
        VERBATIM)
    target_sources(${target} PRIVATE "${output}")
endfunction()

# The text of a file with "\r" removed. The text is only ever handled as one quoted string:
# shader code is full of ';' and '[', which CMake's list handling would split or swallow.
function(_osgclouds_read_shader path out_var)
    file(READ "${path}" text)
    string(REPLACE "\r" "" text "${text}")
    set(${out_var} "${text}" PARENT_SCOPE)
endfunction()

# Flattens <name> (in SHADER_DIR) as source string <source_number> into <out_var>. The files
# included so far and the next source-string number are global properties: the recursion shares
# them without threading them through every scope.
function(_osgclouds_flatten name source_number out_var)
    _osgclouds_read_shader("${SHADER_DIR}/${name}" rest)
    set(result "")
    set(line 1)
    while(NOT rest STREQUAL "")
        string(FIND "${rest}" "\n" nl)
        if(nl EQUAL -1)
            set(current "${rest}")
            set(rest "")
        else()
            string(SUBSTRING "${rest}" 0 ${nl} current)
            math(EXPR after "${nl} + 1")
            string(SUBSTRING "${rest}" ${after} -1 rest)
        endif()
        if(current MATCHES "^[ \t]*#[ \t]*pragma[ \t]+include[ \t]+([A-Za-z0-9_.-]+)[ \t]*$")
            set(included "${CMAKE_MATCH_1}")
            get_property(seen GLOBAL PROPERTY _OSGCLOUDS_SEEN)
            if(included IN_LIST seen)
                string(APPEND result "// osgClouds: ${included} is already included above\n")
            elseif(NOT EXISTS "${SHADER_DIR}/${included}")
                message(FATAL_ERROR "osgClouds shaders: ${name} line ${line}: cannot find the include "
                    "'${included}' in ${SHADER_DIR}")
            else()
                get_property(k GLOBAL PROPERTY _OSGCLOUDS_NEXT_STRING)
                math(EXPR next "${k} + 1")
                set_property(GLOBAL PROPERTY _OSGCLOUDS_NEXT_STRING ${next})
                set_property(GLOBAL APPEND PROPERTY _OSGCLOUDS_SEEN "${included}")
                _osgclouds_flatten("${included}" ${k} body)
                math(EXPR resume "${line} + 1")
                string(APPEND result "// osgClouds: begin ${included} (source string ${k})\n#line 1 ${k}\n"
                    "${body}#line ${resume} ${source_number}\n")
            endif()
        else()
            string(APPEND result "${current}\n")
        endif()
        math(EXPR line "${line} + 1")
    endwhile()
    set(${out_var} "${result}" PARENT_SCOPE)
endfunction()

# Appends to <out_var> the C++ array <array> of raw-string chunks of <text>.
function(_osgclouds_chunks array text out_var)
    set(delim "osgc")
    set(n 0)
    while(TRUE)
        string(FIND "${text}" ")${delim}\"" clash)
        if(clash EQUAL -1)
            break()
        endif()
        math(EXPR n "${n} + 1")
        set(delim "osgc${n}")
    endwhile()
    set(code "const char* const ${array}[] = {\n")
    set(count 0)
    while(NOT text STREQUAL "")
        string(LENGTH "${text}" length)
        if(length GREATER 12000)
            string(SUBSTRING "${text}" 0 12000 piece)
            string(FIND "${piece}" "\n" last REVERSE)
            if(NOT last EQUAL -1)
                math(EXPR keep "${last} + 1")
                string(SUBSTRING "${piece}" 0 ${keep} piece)
            endif()
            string(LENGTH "${piece}" taken)
            string(SUBSTRING "${text}" ${taken} -1 text)
        else()
            set(piece "${text}")
            set(text "")
        endif()
        string(APPEND code "R\"${delim}(${piece})${delim}\",\n")
        math(EXPR count "${count} + 1")
    endwhile()
    if(count EQUAL 0)
        # An empty file: one empty literal, so that the array is never empty.
        string(APPEND code "\"\",\n")
        set(count 1)
    endif()
    string(APPEND code "};\nconst std::size_t ${array}Count = ${count};\n")
    set(${out_var} "${code}" PARENT_SCOPE)
endfunction()

function(_osgclouds_generate)
    _osgclouds_shader_patterns("${SHADER_DIR}" patterns)
    file(GLOB paths ${patterns})
    set(names "")
    foreach(path IN LISTS paths)
        get_filename_component(name "${path}" NAME)
        list(APPEND names "${name}")
    endforeach()
    list(SORT names)
    if(NOT names)
        message(FATAL_ERROR "osgClouds: no shaders in ${SHADER_DIR}")
    endif()

    set(code "// Generated by cmake/EmbedShaders.cmake from the files in shaders/: do not edit.\n")
    string(APPEND code "#include \"render/EmbeddedShaders.h\"\n\nnamespace osgClouds\n{\nnamespace ${NAMESPACE}\n{\n")
    # Declared extern before the definitions: a namespace-scope const has internal linkage otherwise.
    string(APPEND code "extern const detail::EmbeddedShader kEmbeddedShaders[];\n")
    string(APPEND code "extern const std::size_t kEmbeddedShaderCount;\n\nnamespace\n{\n")
    set(table "")
    set(index 0)
    foreach(name IN LISTS names)
        set_property(GLOBAL PROPERTY _OSGCLOUDS_SEEN "${name}")
        set_property(GLOBAL PROPERTY _OSGCLOUDS_NEXT_STRING 1)
        _osgclouds_flatten("${name}" 0 flat)
        _osgclouds_read_shader("${SHADER_DIR}/${name}" raw)
        string(APPEND code "// ${name}\n")
        _osgclouds_chunks("kRaw${index}" "${raw}" raw_code)
        _osgclouds_chunks("kFlat${index}" "${flat}" flat_code)
        string(APPEND code "${raw_code}${flat_code}\n")
        string(APPEND table "    {\"${name}\", kRaw${index}, kRaw${index}Count, kFlat${index}, kFlat${index}Count},\n")
        math(EXPR index "${index} + 1")
    endforeach()
    string(APPEND code "} // namespace\n\nconst detail::EmbeddedShader kEmbeddedShaders[] = {\n${table}};\n")
    string(APPEND code "const std::size_t kEmbeddedShaderCount = ${index};\n\n")
    string(APPEND code "} // namespace ${NAMESPACE}\n} // namespace osgClouds\n")
    file(WRITE "${OUTPUT}" "${code}")
endfunction()

if(CMAKE_SCRIPT_MODE_FILE)
    if(NOT SHADER_DIR OR NOT OUTPUT)
        message(FATAL_ERROR "usage: cmake -DSHADER_DIR=<dir> -DOUTPUT=<file.cpp> [-DNAMESPACE=<ns>] -P EmbedShaders.cmake")
    endif()
    if(NOT NAMESPACE)
        set(NAMESPACE detail)
    endif()
    _osgclouds_generate()
endif()
