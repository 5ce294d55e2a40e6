# The benchmark plots (bench/run.sh runs it in BUILD/bench, where bench_report
# wrote the .dat files): size.png, cost.png, cores.png.
set terminal pngcairo size 760,400 font ",9" noenhanced
set format x "%.0s%c"
set key top left box opaque
set grid
set style data linespoints
set output "size.png"
set multiplot layout 1,2 title "cagedeform: throughput against size (constant = cost linear in the size)"
set logscale x
set xlabel "model points (176-triangle cage)"
set ylabel "bind, M pairs/s"
set y2label "interpolation, G weights/s"
set ytics nomirror
set y2tics
set yrange [0:*]
set y2range [0:*]
plot "size_points.dat" using 1:6 title "bind" pt 7, "" using 1:7 axes x1y2 title "interpolation" pt 5
set xlabel "cage triangles (fixed points)"
plot "size_cages.dat" using 2:6 title "bind" pt 7, "" using 2:7 axes x1y2 title "interpolation" pt 5
unset multiplot
set output "cost.png"
unset y2tics
unset y2label
set ytics mirror
set logscale xy
set yrange [*:*]
set key top left
set title "cagedeform: time against work (slope 1 = linear growth)"
set xlabel "points x cage triangles (bind), points x cage vertices (interpolation)"
set ylabel "time"
set format y "%.0s %cs"
set fit quiet
set fit logfile "/dev/null"
fb(x) = a * x
fi(x) = c * x
a = 1e-8
c = 1e-9
fit fb(x) "size_points.dat" using 8:4 via a
fit fi(x) "size_points.dat" using 9:5 via c
plot "size_points.dat" using 8:4 title "bind, model size" pt 7, \
     "size_cages.dat" using 8:4 title "bind, cage size" pt 6, \
     "size_points.dat" using 9:5 title "interpolation, model size" pt 5, \
     "size_cages.dat" using 9:5 title "interpolation, cage size" pt 4, \
     fb(x) with lines dt 2 lc rgb "gray" title "linear", fi(x) with lines dt 2 lc rgb "gray" notitle
set output "cores.png"
unset logscale
set format y "%g"
set title "cagedeform: speed-up against threads (one process per thread count)"
set xlabel "threads (POCL_MAX_PTHREAD_COUNT)"
set ylabel "speed-up over 1 thread"
set xrange [0.8:*]
set yrange [0:*]
set xtics 1
plot "threads.dat" using 1:10 title "bind" pt 7, "" using 1:11 title "interpolation" pt 5, \
     "" using 1:12 title "batched interpolation" pt 9, "" using 1:13 title "OpenBLAS sgemm" pt 11, \
     "" using 1:8 title "limit: read bandwidth" dt 3 pt 1, "" using 1:9 title "limit: FMA peak" dt 3 pt 2, \
     x with lines lc rgb "gray" title "linear"
