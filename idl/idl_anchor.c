/* The generated type support is compiled into this library (see CMakeLists.txt). */
