#pragma once
// SB_READ(out, expr): the config loaders' one idiom. `expr` is a ConfigFile
// getter (a LoadResult); on error the enclosing loader returns that error
// (it names the file, the key and the problem), else `out` gets the value.
#define SB_READ(out, expr)                               \
    do {                                                 \
        auto sb_read_value_ = (expr);                    \
        if (!sb_read_value_)                             \
            return Unexpected<LoadError>{sb_read_value_.error()}; \
        out = *sb_read_value_;                           \
    } while (0)
