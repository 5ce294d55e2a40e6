// OBJ reading for cagedeform: the project's only C++ translation unit.
//
// Two passes over the file, which is read whole into memory:
//
//  1. A strict line scan (Scanner below) validates every line tinyobjloader
//     would act on and refuses, with "PATH: line N: element: problem", what
//     tinyobjloader would silently accept: index 0, indices out of range
//     (after resolving relative ones), malformed index tokens, faces with
//     fewer than 3 corners, non-numeric or non-finite numbers, short v lines,
//     control bytes (binary data).  It also keeps what tinyobjloader cannot
//     give back exactly or at all:
//       - coordinates: tinyobjloader's own number parser is not correctly
//         rounded (about half of real-world values come out one ulp off),
//         so positions and texture coordinates are parsed here, exactly as
//         strtod does in the C locale (exact fast path, strtod otherwise);
//       - the mtllib file names (LoadObj only hands them to a MaterialReader)
//         and usemtl names (material_ids are -1 unless the .mtl is found);
//       - 'g' versus 'o' (both become shape_t::name, and an 'o' followed by
//         a 'g' loses the object name);
//       - polygons of more than 255 corners (num_face_vertices is uint8).
//     Lines tinyobjloader does not need (comments, unknown keywords, l, p)
//     are turned into comments in the private copy handed to it, so that
//     its extensions (vw, t) never see hostile input.
//  2. tinyobjloader (triangulate = false) parses the checked text; its
//     polygons, per-corner v/vt/vn indices and smoothing groups are used, and
//     compared corner by corner (count and a hash) with what the scan saw.
//
// The polygons are then fan-triangulated (p0, pk, pk+1) here.  No C++
// exception leaves this file.

// tinyobjloader is compiled in with double precision, in a namespace of
// its own and with hidden symbols, so that an application that links
// another tinyobjloader (e.g. Debian's float build) clashes with nothing.
#include <cassert>
#include <cctype>
#include <cmath>
#include <cstddef>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <istream>
#include <limits>
#include <map>
#include <set>
#include <sstream>
#include <string>
#include <utility>
#include <vector>
#define TINYOBJLOADER_IMPLEMENTATION
#define TINYOBJLOADER_USE_DOUBLE
#define tinyobj cd_tinyobj
#if defined(__GNUC__)
#pragma GCC visibility push(hidden)
#endif
#include <tiny_obj_loader.h>
#if defined(__GNUC__)
#pragma GCC visibility pop
#endif

#include "io/obj_io.h"
#include "core/input_file.h"

#include <cerrno>
#include <cmath>
#include <cstdarg>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fcntl.h>
#include <locale.h>
#include <memory>
#include <new>
#include <streambuf>
#include <string>
#include <sys/stat.h>
#include <unistd.h>
#include <vector>

#if defined(__GNUC__)
#define CD_OBJ_PRINTF(a, b) __attribute__((format(printf, a, b)))
#else
#define CD_OBJ_PRINTF(a, b)
#endif

namespace {

const int32_t kMaxCount = INT32_MAX - 1; // vertices, texcoords, normals, triangles

// --------------------------------------------------------------------------
// Small helpers

// strerror_r, whichever variant the C library declares (thread-safe): one of the two picks is unused.
__attribute__((unused)) inline const char *errno_text_pick(int r, const char *buf)
{
    return r == 0 ? buf : "unknown error";
}
__attribute__((unused)) inline const char *errno_text_pick(const char *r, const char *) { return r; }
const char *errno_text(int e, char *buf, size_t size)
{
    buf[0] = 0;
    return errno_text_pick(strerror_r(e, buf, size), buf);
}

// The C locale for this thread while a file is read (strtod's decimal point).
struct CLocaleScope {
    locale_t c, old;
    CLocaleScope() : c(newlocale(LC_ALL_MASK, "C", (locale_t)0)), old((locale_t)0)
    {
        if (c) old = uselocale(c);
    }
    ~CLocaleScope()
    {
        if (c) {
            uselocale(old);
            freelocale(c);
        }
    }
};

struct FreeDeleter {
    void operator()(void *p) const { std::free(p); }
};

template <class T> T *alloc_array(size_t n)
{
    if (n > SIZE_MAX / sizeof(T) - 1) throw std::bad_alloc();
    void *p = std::malloc((n ? n : 1) * sizeof(T));
    if (!p) throw std::bad_alloc();
    return static_cast<T *>(p);
}

// A read-only view of our buffer for tinyobjloader's std::istream.
struct MemBuf : public std::streambuf {
    MemBuf(char *b, size_t n) { setg(b, b, b + n); }
};

inline bool is_digit(char c) { return c >= '0' && c <= '9'; }
// The values of v/vt/vn lines come from our own correctly rounded parse;
// tinyobjloader gets "0" in their place: its number parser overflows a
// signed int on long exponents (undefined behaviour) and is not correctly
// rounded.  n numbers take at least 2n characters, so they always fit.
inline void zero_numbers(char *from, char *to, int n)
{
    std::memset(from, ' ', (size_t)(to - from));
    for (int i = 0; i < n && from + 2 * i + 1 < to; i++) from[2 * i + 1] = '0';
}

inline bool is_blank(char c) { return c == ' ' || c == '\t'; }

inline uint64_t mix(uint64_t h, int64_t v)
{
    h ^= (uint64_t)v + 0x9e3779b97f4a7c15ULL + (h << 6) + (h >> 2);
    h *= 0xff51afd7ed558ccdULL;
    return h ^ (h >> 29);
}

const double kPow10[23] = {1e0,  1e1,  1e2,  1e3,  1e4,  1e5,  1e6,  1e7,  1e8,  1e9,  1e10, 1e11,
                           1e12, 1e13, 1e14, 1e15, 1e16, 1e17, 1e18, 1e19, 1e20, 1e21, 1e22};

enum NumResult { NUM_OK, NUM_BAD, NUM_NONFINITE };

bool looks_nonfinite(const char *s, const char *e)
{
    if (s < e && (*s == '+' || *s == '-')) s++;
    if (e - s < 3) return false;
    char a = (char)(s[0] | 0x20), b = (char)(s[1] | 0x20), c = (char)(s[2] | 0x20);
    return (a == 'n' && b == 'a' && c == 'n') || (a == 'i' && b == 'n' && c == 'f');
}

// Parses a decimal number filling [s, e) exactly as strtod would (correct
// rounding), but accepts only [+-](digits[.digits]|.digits)[(e|E)[+-]digits].
NumResult parse_double(const char *s, const char *e, double *out, std::string &scratch)
{
    const char *p = s;
    bool neg = false;
    if (p < e && (*p == '+' || *p == '-')) {
        neg = *p == '-';
        p++;
    }
    uint64_t m = 0;
    int nd = 0;        // significant digits in m
    bool lost = false; // digits that did not fit in m
    bool digits = false;
    int64_t exp10 = 0;
    while (p < e && is_digit(*p)) {
        digits = true;
        if (nd < 19) {
            if (m || *p != '0') {
                m = m * 10 + (uint64_t)(*p - '0');
                nd++;
            }
        } else {
            lost = true;
        }
        p++;
    }
    if (p < e && *p == '.') {
        p++;
        while (p < e && is_digit(*p)) {
            digits = true;
            if (nd < 19) {
                if (m || *p != '0') {
                    m = m * 10 + (uint64_t)(*p - '0');
                    nd++;
                }
                exp10--;
            } else {
                lost = true;
            }
            p++;
        }
    }
    if (!digits) return looks_nonfinite(s, e) ? NUM_NONFINITE : NUM_BAD;
    if (p < e && (*p == 'e' || *p == 'E')) {
        p++;
        bool eneg = false;
        if (p < e && (*p == '+' || *p == '-')) {
            eneg = *p == '-';
            p++;
        }
        if (p == e || !is_digit(*p)) return NUM_BAD;
        int64_t ev = 0;
        while (p < e && is_digit(*p)) {
            if (ev < 1000000) ev = ev * 10 + (*p - '0');
            p++;
        }
        exp10 += eneg ? -ev : ev;
    }
    if (p != e) return NUM_BAD;
    if (!lost && m <= (1ULL << 53)) {
        double v;
        bool fast = true;
        if (m == 0) v = 0.0;
        else if (exp10 == 0) v = (double)m;
        else if (exp10 < 0 && exp10 >= -22) v = (double)m / kPow10[-exp10]; // one correctly rounded operation
        else if (exp10 > 0 && exp10 <= 22) v = (double)m * kPow10[exp10];
        else fast = false;
        if (fast) {
            *out = neg ? -v : v;
            return NUM_OK;
        }
    }
    scratch.assign(s, (size_t)(e - s));
    char *end = NULL;
    double v = std::strtod(scratch.c_str(), &end);
    if (end != scratch.c_str() + scratch.size()) return NUM_BAD;
    if (!std::isfinite(v)) return NUM_NONFINITE;
    *out = v;
    return NUM_OK;
}

// --------------------------------------------------------------------------
// The validating scan

struct ForwardRef {
    int64_t index; // largest 0-based index seen that was not yet defined
    int64_t line;
    int corner;
    const char *what, *elem;
    std::string token;
    ForwardRef() : index(-1), line(0), corner(0), what(""), elem("") {}
};

struct Scanner {
    const char *path;
    char *err;
    size_t err_size;
    int64_t line;

    std::vector<double> pos, tex;
    int tex_dims;
    int64_t nvn;
    std::vector<int32_t> face_size;
    int64_t corners;
    uint64_t hash;
    bool any_vt, any_vn;
    ForwardRef fwd[3]; // v, vt, vn

    std::string pool;                // names, each NUL-terminated
    std::vector<size_t> name_offset; // into pool
    std::vector<int32_t> mtllibs;
    int32_t cur_o, cur_g, cur_m;
    std::vector<cd_obj_run> runs; // smoothing filled later
    std::string scratch;

    Scanner(const char *path_, char *err_, size_t err_size_)
        : path(path_), err(err_), err_size(err_size_), line(0), tex_dims(0), nvn(0), corners(0),
          hash(0x243f6a8885a308d3ULL), any_vt(false), any_vn(false), cur_o(-1), cur_g(-1), cur_m(-1)
    {}

    // "PATH: line N: ..." (eof: "PATH: line N (end of file): ...").
    cd_status fail_at(int64_t at_line, const char *fmt, ...) CD_OBJ_PRINTF(3, 4)
    {
        if (err && err_size) {
            int n = std::snprintf(err, err_size, "%s: line %lld%s: ", path,
                                  (long long)(at_line < 0   ? -at_line
                                              : at_line > 0 ? at_line
                                                            : 1),
                                  at_line <= 0 ? " (end of file)" : "");
            if (n >= 0 && (size_t)n < err_size) {
                va_list ap;
                va_start(ap, fmt);
                std::vsnprintf(err + n, err_size - (size_t)n, fmt, ap);
                va_end(ap);
            }
        }
        return CD_ERR_INPUT;
    }

    // A token for a message: at most 40 bytes, non-ASCII shown as '?'.
    static std::string show(const char *s, const char *e)
    {
        std::string r;
        for (const char *p = s; p < e && r.size() < 40; p++)
            r += ((unsigned char)*p >= 0x20 && (unsigned char)*p < 0x7f) ? *p : '?';
        if (e - s > 40) r += "...";
        return r;
    }

    int32_t add_name(const char *s, const char *e)
    {
        while (s < e && is_blank(*s)) s++;
        while (e > s && is_blank(e[-1])) e--;
        if (name_offset.size() >= (size_t)kMaxCount) throw std::bad_alloc();
        name_offset.push_back(pool.size());
        pool.append(s, (size_t)(e - s));
        pool.push_back('\0');
        return (int32_t)(name_offset.size() - 1);
    }

    // Numbers of a v / vt / vn line into vals; returns how many.
    cd_status numbers(const char *what, const char *p, const char *e, int max_count, double *vals, int *count)
    {
        int n = 0;
        for (;;) {
            while (p < e && is_blank(*p)) p++;
            if (p == e) break;
            const char *t = p;
            while (p < e && !is_blank(*p)) p++;
            if (n == max_count)
                return fail_at(line, "%s: more than %d values ('%s')", what, max_count, show(t, p).c_str());
            NumResult r = parse_double(t, p, &vals[n], scratch);
            if (r == NUM_BAD)
                return fail_at(line, "%s: value %d ('%s') is not a number", what, n + 1, show(t, p).c_str());
            if (r == NUM_NONFINITE)
                return fail_at(line, "%s: value %d ('%s') is not a finite number", what, n + 1, show(t, p).c_str());
            n++;
        }
        *count = n;
        return CD_OK;
    }

    // One index of a corner: [+-]digits.  Saturates huge values.
    static bool parse_index(const char *&p, const char *e, int64_t *v)
    {
        bool neg = false;
        if (p < e && (*p == '+' || *p == '-')) {
            neg = *p == '-';
            p++;
        }
        if (p == e || !is_digit(*p)) return false;
        int64_t x = 0;
        while (p < e && is_digit(*p)) {
            if (x < ((int64_t)1 << 40)) x = x * 10 + (*p - '0');
            p++;
        }
        *v = neg ? -x : x;
        return true;
    }

    // Resolves one OBJ index against `defined` elements seen so far.
    cd_status resolve(const char *what, int kind, int64_t idx, int64_t defined, const char *elem, int corner,
                      const char *t, const char *te, int64_t *out)
    {
        static const char *const names[3] = {"vertex", "texture coordinate", "normal"};
        static const char *const plural[3] = {"vertices", "texture coordinates", "normals"};
        if (idx == 0)
            return fail_at(line, "%s: %s %d ('%s'): %s index 0 is invalid (OBJ indices start at 1)", what, elem, corner,
                           show(t, te).c_str(), names[kind]);
        if (idx < 0) {
            int64_t r = defined + idx;
            if (r < 0)
                return fail_at(line,
                               "%s: %s %d ('%s'): relative %s index %lld is out of range (%lld %s "
                               "before this line)",
                               what, elem, corner, show(t, te).c_str(), names[kind], (long long)idx, (long long)defined,
                               plural[kind]);
            *out = r;
            return CD_OK;
        }
        if (idx > kMaxCount)
            return fail_at(line, "%s: %s %d ('%s'): %s index is out of range (at most %d %s)", what, elem, corner,
                           show(t, te).c_str(), names[kind], (int)kMaxCount, plural[kind]);
        int64_t r = idx - 1;
        if (r >= defined && r > fwd[kind].index) { // checked at the end of the file
            fwd[kind].index = r;
            fwd[kind].line = line;
            fwd[kind].corner = corner;
            fwd[kind].what = what;
            fwd[kind].elem = elem;
            fwd[kind].token.assign(t, (size_t)(te - t));
        }
        *out = r;
        return CD_OK;
    }

    // f, l or p line: corners "v", "v/vt", "v//vn", "v/vt/vn".
    cd_status corners_of(char kw, const char *p, const char *e)
    {
        const char *what = kw == 'f' ? "f" : kw == 'l' ? "l" : "p";
        const char *elem = kw == 'f' ? "corner" : "element";
        int64_t nv = (int64_t)(pos.size() / 3), nvt = (int64_t)(tex.size() / 3);
        int64_t n = 0;
        uint64_t h = hash;
        for (;;) {
            while (p < e && is_blank(*p)) p++;
            if (p == e) break;
            const char *t = p;
            while (p < e && !is_blank(*p)) p++;
            const char *te = p;
            int corner = n < INT32_MAX ? (int)(n + 1) : INT32_MAX;
            const char *q = t;
            int64_t iv = 0, ivt = 0, ivn = 0;
            bool has_vt = false, has_vn = false, ok = parse_index(q, te, &iv);
            if (ok && q < te) {
                ok = *q == '/';
                q++;
                if (ok && q < te && *q != '/') {
                    ok = parse_index(q, te, &ivt);
                    has_vt = true;
                }
                if (ok && q < te) {
                    ok = *q == '/';
                    q++;
                    if (ok) ok = parse_index(q, te, &ivn);
                    has_vn = true;
                }
                if (ok && !has_vt && !has_vn) ok = false; // "v/" alone
                if (ok && q != te) ok = false;
            }
            if (!ok)
                return fail_at(line,
                               "%s: %s %d ('%s'): malformed index (expected v, v/vt, v//vn or "
                               "v/vt/vn)",
                               what, elem, corner, show(t, te).c_str());
            int64_t rv = -1, rvt = -1, rvn = -1;
            cd_status st = resolve(what, 0, iv, nv, elem, corner, t, te, &rv);
            if (st == CD_OK && has_vt) st = resolve(what, 1, ivt, nvt, elem, corner, t, te, &rvt);
            if (st == CD_OK && has_vn) st = resolve(what, 2, ivn, nvn, elem, corner, t, te, &rvn);
            if (st != CD_OK) return st;
            if (kw == 'f') {
                h = mix(mix(mix(h, rv), rvt), rvn);
                any_vt |= has_vt;
                any_vn |= has_vn;
            }
            n++;
        }
        int64_t need = kw == 'f' ? 3 : kw == 'l' ? 2 : 1;
        if (n < need) {
            if (kw == 'f') return fail_at(line, "f: face with %lld vertices (at least 3 needed)", (long long)n);
            return fail_at(line, "%s: %lld elements (at least %lld needed)", what, (long long)n, (long long)need);
        }
        if (kw == 'f') {
            if (n > kMaxCount) return fail_at(line, "f: face with too many vertices");
            hash = h;
            corners += n;
            int64_t face = (int64_t)face_size.size();
            face_size.push_back((int32_t)n);
            if (runs.empty() || runs.back().object != cur_o || runs.back().group != cur_g ||
                runs.back().material != cur_m) {
                cd_obj_run r;
                r.first_face = face;
                r.object = cur_o;
                r.group = cur_g;
                r.material = cur_m;
                r.smoothing = 0;
                runs.push_back(r);
            }
        }
        return CD_OK;
    }

    // Scans [b, end); rewrites lines tinyobjloader must not act on.
    cd_status scan(char *b, char *end)
    {
        char *p = b;
        while (p < end) {
            line++;
            char *s = p, *q = p;
            for (;;) {
                if (q == end) break;
                unsigned char c = (unsigned char)*q;
                if (c >= 0x20 && c != 0x7f) {
                    q++;
                    continue;
                }
                if (c == '\t') {
                    q++;
                    continue;
                }
                if (c == '\n' || c == '\r') break;
                return fail_at(line, "binary data (byte 0x%02x in column %lld): not an OBJ text file", c,
                               (long long)(q - s + 1));
            }
            char *le = q; // line end
            if (q < end) p = (*q == '\r' && q + 1 < end && q[1] == '\n') ? q + 2 : q + 1;
            else p = end;

            char *k = s;
            while (k < le && is_blank(*k)) k++;
            if (k == le || *k == '#') continue;
            char *ke = k;
            while (ke < le && !is_blank(*ke)) ke++;
            size_t kl = (size_t)(ke - k);
            char kw0 = *k;

            bool numeric = (kl == 1 && (kw0 == 'v' || kw0 == 'f' || kw0 == 'l' || kw0 == 'p' || kw0 == 's')) ||
                           (kl == 2 && kw0 == 'v' && (k[1] == 't' || k[1] == 'n'));
            if (numeric) { // a trailing "# comment" is blanked for tinyobjloader
                for (char *c = ke; c < le; c++) {
                    if (*c == '#' && is_blank(c[-1])) {
                        std::memset(c, ' ', (size_t)(le - c));
                        le = c;
                        break;
                    }
                }
            }
            cd_status st = CD_OK;
            if (kl == 1 && kw0 == 'v') {
                double v[7];
                int n = 0;
                st = numbers("v", ke, le, 7, v, &n);
                if (st == CD_OK && n < 3) st = fail_at(line, "v: %d coordinate%s (3 needed)", n, n == 1 ? "" : "s");
                if (st == CD_OK && pos.size() / 3 >= (size_t)kMaxCount) st = fail_at(line, "v: too many vertices");
                if (st == CD_OK) {
                    pos.push_back(v[0]);
                    pos.push_back(v[1]);
                    pos.push_back(v[2]);
                    zero_numbers(ke, le, n);
                }
            } else if (kl == 2 && kw0 == 'v' && k[1] == 't') {
                double v[3] = {0, 0, 0};
                int n = 0;
                st = numbers("vt", ke, le, 3, v, &n);
                if (st == CD_OK && n < 1) st = fail_at(line, "vt: no values (1 to 3 needed)");
                if (st == CD_OK && tex.size() / 3 >= (size_t)kMaxCount)
                    st = fail_at(line, "vt: too many texture coordinates");
                if (st == CD_OK) {
                    if (n > tex_dims) tex_dims = n;
                    tex.push_back(v[0]);
                    tex.push_back(v[1]);
                    tex.push_back(v[2]);
                    zero_numbers(ke, le, n);
                }
            } else if (kl == 2 && kw0 == 'v' && k[1] == 'n') {
                double v[3];
                int n = 0;
                st = numbers("vn", ke, le, 3, v, &n);
                if (st == CD_OK && n < 3) st = fail_at(line, "vn: %d value%s (3 needed)", n, n == 1 ? "" : "s");
                if (st == CD_OK && nvn >= kMaxCount) st = fail_at(line, "vn: too many normals");
                if (st == CD_OK) {
                    nvn++;
                    zero_numbers(ke, le, n);
                }
            } else if (kl == 1 && kw0 == 'f') {
                st = corners_of('f', ke, le);
            } else if (kl == 1 && (kw0 == 'l' || kw0 == 'p')) {
                st = corners_of(kw0, ke, le); // checked, not kept
                *k = '#';
            } else if (kl == 1 && kw0 == 'g') {
                cur_g = add_name(ke, le);
            } else if (kl == 1 && kw0 == 'o') {
                cur_o = add_name(ke, le);
            } else if (kl == 6 && std::memcmp(k, "usemtl", 6) == 0) {
                cur_m = add_name(ke, le);
            } else if (kl == 6 && std::memcmp(k, "mtllib", 6) == 0) {
                mtllibs.push_back(add_name(ke, le));
            } else if (kl == 1 && kw0 == 's') {
                // smoothing group: anything goes (tinyobjloader reads it)
            } else {
                *k = '#'; // unknown statement: ignored by both
            }
            if (st != CD_OK) return st;
        }
        return CD_OK;
    }

    cd_status finish()
    {
        static const char *const plural[3] = {"vertices", "texture coordinates", "normals"};
        static const char *const names[3] = {"vertex", "texture coordinate", "normal"};
        int64_t counts[3] = {(int64_t)(pos.size() / 3), (int64_t)(tex.size() / 3), nvn};
        int64_t eof = -(line > 0 ? line : 1);
        if (counts[0] == 0)
            return fail_at(eof, "no vertices (%s)", line == 0 ? "empty file" : "no 'v' line in the file");
        for (int kind = 0; kind < 3; kind++) {
            const ForwardRef &f = fwd[kind];
            if (f.index >= counts[kind])
                return fail_at(f.line,
                               "%s: %s %d ('%s'): %s index %lld is out of range (%lld %s in the "
                               "file)",
                               f.what, f.elem, f.corner, show(f.token.data(), f.token.data() + f.token.size()).c_str(),
                               names[kind], (long long)(f.index + 1), (long long)counts[kind], plural[kind]);
        }
        if (face_size.empty()) return fail_at(eof, "no faces (no 'f' line in the file)");
        int64_t tris = corners - 2 * (int64_t)face_size.size();
        if (tris > kMaxCount) return fail_at(eof, "too many triangles (%lld)", (long long)tris);
        return CD_OK;
    }
};

// --------------------------------------------------------------------------

cd_status read_whole_file(const char *path, char **out, size_t *out_len, char *err, size_t err_size)
{
    char ebuf[256];
    *out = NULL;
    *out_len = 0;
    int why = 0;
    int fd = cd_input_open(path, &why, err, err_size); /* a regular file: no FIFO waited on, no device */
    if (fd < 0) return why == CD_INPUT_NOT_REGULAR ? CD_ERR_INPUT : CD_ERR_IO;
    struct stat stt;
    if (fstat(fd, &stt) != 0) {
        int e = errno;
        close(fd);
        std::snprintf(err, err_size, "cannot read %s: %s", path, errno_text(e, ebuf, sizeof ebuf));
        return CD_ERR_IO;
    }
    // Room for the whole file, its terminating NUL and the read that sees
    // the end; a file that grows meanwhile (or a pipe) grows the buffer.
    size_t cap = 1 << 16;
    if (S_ISREG(stt.st_mode) && stt.st_size > 0 && (uint64_t)stt.st_size < SIZE_MAX / 4) cap = (size_t)stt.st_size + 2;
    char *buf = static_cast<char *>(std::malloc(cap));
    if (!buf) {
        close(fd);
        std::snprintf(err, err_size, "%s: out of memory reading %zu bytes", path, cap);
        return CD_ERR_MEMORY;
    }
    size_t len = 0;
    for (;;) {
        if (len + 1 >= cap) {
            if (cap > SIZE_MAX / 2) {
                std::free(buf);
                close(fd);
                std::snprintf(err, err_size, "%s: file too large", path);
                return CD_ERR_MEMORY;
            }
            char *nb = static_cast<char *>(std::realloc(buf, cap * 2));
            if (!nb) {
                std::free(buf);
                close(fd);
                std::snprintf(err, err_size, "%s: out of memory reading %zu bytes", path, cap * 2);
                return CD_ERR_MEMORY;
            }
            buf = nb;
            cap *= 2;
        }
        ssize_t r = read(fd, buf + len, cap - 1 - len);
        if (r < 0) {
            if (errno == EINTR) continue;
            int e = errno;
            std::free(buf);
            close(fd);
            std::snprintf(err, err_size, "error reading %s: %s", path, errno_text(e, ebuf, sizeof ebuf));
            return CD_ERR_IO;
        }
        if (r == 0) break;
        // Binary data (e.g. /dev/zero) stops the reading at once; the scan
        // reports it with its line.
        bool nul = std::memchr(buf + len, 0, (size_t)r) != NULL;
        len += (size_t)r;
        if (nul) break;
    }
    close(fd);
    buf[len] = 0;
    *out = buf;
    *out_len = len;
    return CD_OK;
}

// The file's text without a UTF-8 byte order mark or a DOS end-of-file mark.
cd_status load_text(const char *path, std::unique_ptr<char, FreeDeleter> &hold, char **b, char **end, char *err,
                    size_t err_size)
{
    char *raw = NULL;
    size_t len = 0;
    cd_status st = read_whole_file(path, &raw, &len, err, err_size);
    if (st != CD_OK) return st;
    hold.reset(raw);
    *b = raw;
    *end = raw + len;
    if (len >= 3 && (unsigned char)raw[0] == 0xef && (unsigned char)raw[1] == 0xbb && (unsigned char)raw[2] == 0xbf)
        *b += 3;                                   // UTF-8 byte order mark
    if (*end > *b && (*end)[-1] == 0x1a) (*end)--; // DOS end-of-file mark
    return CD_OK;
}

// tinyobjloader on the checked text; its counts must be the validator's.
cd_status run_tinyobj(const char *path, const char *b, const char *end, const Scanner &sc, tinyobj::attrib_t &attrib,
                      std::vector<tinyobj::shape_t> &shapes, char *err, size_t err_size)
{
    std::vector<tinyobj::material_t> materials;
    std::string terr;
    bool ok;
    {
        MemBuf mb(const_cast<char *>(b), (size_t)(end - b));
        std::istream is(&mb);
        ok = tinyobj::LoadObj(&attrib, &shapes, &materials, NULL, &terr, &is, NULL,
                              /*triangulate=*/false, /*default_vcols_fallback=*/false);
    }
    while (!terr.empty() && (terr.back() == '\n' || terr.back() == '.')) terr.pop_back();
    if (!ok) {
        std::snprintf(err, err_size, "%s: tinyobjloader: %s", path, terr.c_str());
        return CD_ERR_INPUT;
    }
    const int64_t nv = (int64_t)(sc.pos.size() / 3), nvt = (int64_t)(sc.tex.size() / 3);
    const int64_t nfaces = (int64_t)sc.face_size.size();
    if ((int64_t)(attrib.vertices.size() / 3) != nv || (int64_t)(attrib.normals.size() / 3) != sc.nvn ||
        (int64_t)(attrib.texcoords.size() / 2) != nvt) {
        std::snprintf(err, err_size, "%s: tinyobjloader read %zu/%zu/%zu v/vt/vn, the validator %lld/%lld/%lld", path,
                      attrib.vertices.size() / 3, attrib.texcoords.size() / 2, attrib.normals.size() / 3, (long long)nv,
                      (long long)nvt, (long long)sc.nvn);
        return CD_ERR_INTERNAL;
    }
    int64_t tf = 0, tc = 0;
    for (size_t i = 0; i < shapes.size(); i++) {
        tf += (int64_t)shapes[i].mesh.num_face_vertices.size();
        tc += (int64_t)shapes[i].mesh.indices.size();
    }
    if (tf != nfaces || tc != sc.corners) {
        std::snprintf(err, err_size,
                      "%s: tinyobjloader read %lld faces with %lld corners, the validator %lld with %lld", path,
                      (long long)tf, (long long)tc, (long long)nfaces, (long long)sc.corners);
        return CD_ERR_INTERNAL;
    }
    return CD_OK;
}

// Positions and texture coordinates from the validator; the face arrays allocated.
void copy_vertices(cd_obj_data *d, Scanner &sc)
{
    const int64_t nvt = (int64_t)(sc.tex.size() / 3);
    d->vertex_count = (int32_t)(sc.pos.size() / 3);
    d->positions = alloc_array<double>(sc.pos.size());
    std::memcpy(d->positions, sc.pos.data(), sc.pos.size() * sizeof(double));
    std::vector<double>().swap(sc.pos);
    d->texcoord_count = (int32_t)nvt;
    d->texcoord_dims = sc.tex_dims;
    if (nvt) {
        d->texcoords = alloc_array<double>(sc.tex.size());
        std::memcpy(d->texcoords, sc.tex.data(), sc.tex.size() * sizeof(double));
    }
    d->normal_count = (int32_t)sc.nvn;
    d->face_count = (int64_t)sc.face_size.size();
    d->corner_count = sc.corners;
    d->face_start = alloc_array<int64_t>((size_t)d->face_count + 1);
    d->corner_vertex = alloc_array<int32_t>((size_t)sc.corners);
    if (sc.any_vt) d->corner_texcoord = alloc_array<int32_t>((size_t)sc.corners);
    if (sc.any_vn) d->corner_normal = alloc_array<int32_t>((size_t)sc.corners);
}

// The corners of every face from tinyobjloader, checked against the validator
// (sizes, ranges, a hash of the indices); the faces' smoothing groups.
cd_status copy_faces(const char *path, cd_obj_data *d, const Scanner &sc, const std::vector<tinyobj::shape_t> &shapes,
                     std::vector<uint32_t> &smoothing, char *err, size_t err_size)
{
    const int64_t nv = d->vertex_count, nvt = d->texcoord_count;
    uint64_t h = 0x243f6a8885a308d3ULL;
    int64_t face = 0, corner = 0;
    for (size_t i = 0; i < shapes.size(); i++) {
        const tinyobj::mesh_t &m = shapes[i].mesh;
        size_t k = 0;
        for (size_t f = 0; f < m.num_face_vertices.size(); f++, face++) {
            int32_t n = sc.face_size[(size_t)face];
            // num_face_vertices is 8 bits: a 300-gon reads as 44
            if ((n & 0xff) != (int32_t)m.num_face_vertices[f] || k + (size_t)n > m.indices.size()) {
                std::snprintf(err, err_size, "%s: tinyobjloader read face %lld with %d corners, the validator with %d",
                              path, (long long)face, (int)m.num_face_vertices[f], (int)n);
                return CD_ERR_INTERNAL;
            }
            d->face_start[face] = corner;
            smoothing[(size_t)face] = f < m.smoothing_group_ids.size() ? m.smoothing_group_ids[f] : 0;
            for (int32_t j = 0; j < n; j++, k++, corner++) {
                const tinyobj::index_t &ix = m.indices[k];
                int64_t v = ix.vertex_index, vt = ix.texcoord_index, vn = ix.normal_index;
                h = mix(mix(mix(h, v), vt), vn);
                if (v < 0 || v >= nv || vt < -1 || vt >= nvt || vn < -1 || vn >= sc.nvn) {
                    std::snprintf(err, err_size, "%s: tinyobjloader gave face %lld an index out of range", path,
                                  (long long)face);
                    return CD_ERR_INTERNAL;
                }
                d->corner_vertex[corner] = (int32_t)v;
                if (d->corner_texcoord) d->corner_texcoord[corner] = (int32_t)vt;
                if (d->corner_normal) d->corner_normal[corner] = (int32_t)vn;
            }
        }
    }
    d->face_start[face] = corner;
    if (h != sc.hash) {
        std::snprintf(err, err_size, "%s: tinyobjloader and the validator read different face indices", path);
        return CD_ERR_INTERNAL;
    }
    return CD_OK;
}

// Fan triangulation (p0, pk, pk+1), in polygon order.
void fan_triangulate(cd_obj_data *d)
{
    int64_t tris = d->corner_count - 2 * d->face_count;
    d->triangle_count = (int32_t)tris;
    d->triangles = alloc_array<int32_t>((size_t)tris * 3);
    int32_t *t = d->triangles;
    for (int64_t f = 0; f < d->face_count; f++) {
        const int32_t *c = d->corner_vertex + d->face_start[f];
        int64_t n = d->face_start[f + 1] - d->face_start[f];
        for (int64_t j = 1; j + 1 < n; j++) {
            *t++ = c[0];
            *t++ = c[j];
            *t++ = c[j + 1];
        }
    }
}

// Runs: the scan's object/group/material runs split where the smoothing
// group (from tinyobjloader) changes.
void build_runs(cd_obj_data *d, const Scanner &sc, const std::vector<uint32_t> &smoothing)
{
    std::vector<cd_obj_run> runs;
    size_t r = 0;
    for (int64_t f = 0; f < d->face_count; f++) {
        bool next = r + 1 < sc.runs.size() && sc.runs[r + 1].first_face == f;
        if (next) r++;
        if (f == 0 || next || smoothing[(size_t)f] != runs.back().smoothing) {
            if (runs.size() >= (size_t)kMaxCount) throw std::bad_alloc();
            cd_obj_run x = sc.runs[r];
            x.first_face = f;
            x.smoothing = smoothing[(size_t)f];
            runs.push_back(x);
        }
    }
    d->run_count = (int32_t)runs.size();
    d->runs = alloc_array<cd_obj_run>(runs.size());
    std::memcpy(d->runs, runs.data(), runs.size() * sizeof(cd_obj_run));
}

// Object, group and material names (one block holding every name) and the mtllib lines.
void copy_names(cd_obj_data *d, const Scanner &sc)
{
    size_t names = sc.name_offset.size();
    d->name_count = (int32_t)names;
    d->names = alloc_array<char *>(names + 1);
    d->names[0] = alloc_array<char>(sc.pool.size() + 1);
    std::memcpy(d->names[0], sc.pool.data(), sc.pool.size());
    d->names[0][sc.pool.size()] = 0;
    for (size_t i = 1; i < names; i++) d->names[i] = d->names[0] + sc.name_offset[i];
    d->mtllib_count = (int32_t)sc.mtllibs.size();
    d->mtllibs = alloc_array<int32_t>(sc.mtllibs.size());
    if (!sc.mtllibs.empty()) std::memcpy(d->mtllibs, sc.mtllibs.data(), sc.mtllibs.size() * sizeof(int32_t));
}

// Reads an OBJ: our own validating scan first (errors with line numbers),
// then tinyobjloader on the same text, cross-checked against the scan.
cd_status read_obj(const char *path, cd_obj_data **out, char *err, size_t err_size)
{
    CLocaleScope c_locale;
    std::unique_ptr<char, FreeDeleter> hold;
    char *b = NULL, *end = NULL;
    cd_status st = load_text(path, hold, &b, &end, err, err_size);
    if (st != CD_OK) return st;
    Scanner sc(path, err, err_size);
    st = sc.scan(b, end);
    if (st == CD_OK) st = sc.finish();
    if (st != CD_OK) return st;
    tinyobj::attrib_t attrib;
    std::vector<tinyobj::shape_t> shapes;
    st = run_tinyobj(path, b, end, sc, attrib, shapes, err, err_size);
    if (st != CD_OK) return st;

    std::unique_ptr<cd_obj_data, void (*)(cd_obj_data *)> d(
        static_cast<cd_obj_data *>(std::calloc(1, sizeof(cd_obj_data))), cd_obj_free);
    if (!d) throw std::bad_alloc();
    copy_vertices(d.get(), sc);
    std::vector<uint32_t> smoothing((size_t)d->face_count);
    st = copy_faces(path, d.get(), sc, shapes, smoothing, err, err_size);
    if (st != CD_OK) return st;
    std::vector<tinyobj::shape_t>().swap(shapes);
    fan_triangulate(d.get());
    build_runs(d.get(), sc, smoothing);
    copy_names(d.get(), sc);
    *out = d.release();
    return CD_OK;
}

} // namespace

extern "C" cd_status cd_obj_read(const char *path, cd_obj_data **out, char *err, size_t err_size)
{
    char dummy[1];
    if (!err || !err_size) {
        err = dummy;
        err_size = sizeof dummy;
    }
    err[0] = 0;
    if (!out) {
        std::snprintf(err, err_size, "cd_obj_read: out is NULL");
        return CD_ERR_ARGUMENT;
    }
    *out = NULL;
    if (!path) {
        std::snprintf(err, err_size, "cd_obj_read: path is NULL");
        return CD_ERR_ARGUMENT;
    }
    try {
        return read_obj(path, out, err, err_size);
    } catch (const std::bad_alloc &) {
        std::snprintf(err, err_size, "%s: out of memory allocating the mesh while reading", path);
        return CD_ERR_MEMORY;
    } catch (const std::exception &e) {
        std::snprintf(err, err_size, "%s: internal error while reading: %s", path, e.what());
        return CD_ERR_INTERNAL;
    } catch (...) {
        std::snprintf(err, err_size, "%s: internal error while reading", path);
        return CD_ERR_INTERNAL;
    }
}

extern "C" void cd_obj_free(cd_obj_data *d)
{
    if (!d) return;
    std::free(d->positions);
    std::free(d->texcoords);
    std::free(d->face_start);
    std::free(d->corner_vertex);
    std::free(d->corner_texcoord);
    std::free(d->corner_normal);
    std::free(d->triangles);
    std::free(d->runs);
    if (d->names) std::free(d->names[0]);
    std::free(d->names);
    std::free(d->mtllibs);
    std::free(d);
}
