/* The double-double pair near a plane (near_plane.c): its arctangent, for
 * the tests (cd_mvc_pair_near_plane itself is in mvc.h). */
#ifndef CD_NEAR_PLANE_H
#define CD_NEAR_PLANE_H
#include "mvc/double_double.h"
#include "mvc/mvc.h"

/* atan2(s, d) in double-double for s >= 0, not both 0 (careful_pair.c's
 * angle: the octant from min / max). */
cd_dd cd_dd_angle(cd_dd s, cd_dd d);

#endif
